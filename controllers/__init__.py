"""What chooses actions: safety controllers and learned or nominal controllers."""
