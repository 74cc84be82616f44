"""Cable routing with a dexterous hand and tactile sensing (core package)."""

__version__ = "0.1.0"
