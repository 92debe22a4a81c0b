"""The runtime shield: what runs every step, and what reports on it."""

__version__ = "0.1.0"
