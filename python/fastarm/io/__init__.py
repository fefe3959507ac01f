"""File input and output: measurement logs, results, atomic writes."""

from .atomic import atomic_output
from .measurements import read_measurements, write_simulation

__all__ = ["atomic_output", "read_measurements", "write_simulation"]
