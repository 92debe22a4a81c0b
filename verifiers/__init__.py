"""Safety mathematics and certificates. Knows no environment and imports nothing of ours."""
