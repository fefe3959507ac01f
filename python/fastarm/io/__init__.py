"""File input and output: measurement logs (CSV, Parquet, ROS 2 bags), results, atomic writes."""

from .atomic import atomic_output
from .logs import read_log, write_log
from .measurements import read_measurements, write_simulation

__all__ = ["atomic_output", "read_log", "read_measurements", "write_log", "write_simulation"]
