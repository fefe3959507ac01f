"""The exceptions of fastarm: one base class, one subclass per kind of failure.

The Rust core's errors are mapped to these in one place (``crates/fastarm-py/src/errors.rs``);
the Python layer raises them for files and arguments. Invalid settings also subclass
``ValueError`` so that generic code catching ``ValueError`` keeps working.
"""

__all__ = ["FastarmError", "ParameterError", "InputError", "DataError", "NumericalError", "GeometryError"]


class FastarmError(Exception):
    """Base class of every error fastarm raises on purpose."""


class ParameterError(FastarmError, ValueError):
    """A model parameter is unknown, malformed or physically invalid (names it)."""


class InputError(FastarmError, ValueError):
    """An argument is invalid: wrong shape, NaN or Inf, non-increasing time, unknown name."""


class DataError(FastarmError, ValueError):
    """An input file is missing, unreadable or malformed (names the file, row and column)."""


class NumericalError(FastarmError, ArithmeticError):
    """A calculation could not be completed, e.g. a covariance that is not positive definite."""


class GeometryError(FastarmError, ValueError):
    """A point is unreachable, outside the robot's working mode, or within the margin of a
    singularity (names the point and the singularity)."""
