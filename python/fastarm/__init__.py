"""fastarm: state estimation and control of fast and flexible robot manipulators.

A Rust core (the private module ``fastarm._core``) holds every model and algorithm; this
package resolves settings, reads and writes files, draws figures and runs experiments.
"""

from . import estimation, fivebar, identification, par2, robot, tuning
from ._core import __version__
from .errors import DataError, FastarmError, GeometryError, InputError, NumericalError, ParameterError
from .estimation import EstimationResult, estimate
from .identification import Identification, identify
from .tuning import TuningResult, tune

MODELS = estimation.ROBOTS


def simulate(model: str | robot.Robot = "fivebar", **settings):
    """Simulate a robot's truth and noisy sensors; ``settings`` as for the model's ``simulate``
    (five-bar: :func:`fastarm.fivebar.simulate`; an arm from its URDF, a
    :class:`fastarm.robot.Robot`: :func:`fastarm.robot.simulate`)."""
    if isinstance(model, robot.Robot):
        return robot.simulate(model, **settings)
    if model != "fivebar":
        raise InputError(f"unknown model {model!r}; known models: {', '.join(MODELS)}, or a fastarm.robot.Robot")
    return fivebar.simulate(**settings)


__all__ = [
    "__version__",
    "fivebar",
    "par2",
    "robot",
    "MODELS",
    "simulate",
    "estimate",
    "EstimationResult",
    "tuning",
    "tune",
    "TuningResult",
    "identification",
    "identify",
    "Identification",
    "FastarmError",
    "ParameterError",
    "InputError",
    "DataError",
    "NumericalError",
    "GeometryError",
]
