"""Independent NumPy reference implementations, for tests only."""
