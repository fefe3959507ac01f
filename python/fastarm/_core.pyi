"""Type stubs of the private extension module (crates/fastarm-py). Use the public API instead."""

import numpy as np
from numpy.typing import NDArray

__version__: str

def fivebar_parameter_table() -> list[tuple[str, str, str, float]]: ...
def fivebar_parameters(toml_text: str | None = None, overrides: dict[str, float] | None = None) -> dict[str, float]: ...
def fivebar_constants(parameters: dict[str, float] | None = None) -> list[tuple[str, float]]: ...
def fivebar_dynamics(
    formulation: str, x: NDArray[np.float64], u: NDArray[np.float64], parameters: dict[str, float] | None = None
) -> NDArray[np.float64]: ...
def fivebar_energy(states: NDArray[np.float64], parameters: dict[str, float] | None = None) -> NDArray[np.float64]: ...
def fivebar_simulate(
    x0: NDArray[np.float64],
    inputs: NDArray[np.float64],
    dt: float,
    max_step: float,
    measurement_covariance: NDArray[np.float64],
    seed: int,
    parameters: dict[str, float] | None = None,
) -> dict[str, NDArray[np.float64]]: ...
def fivebar_paper_scenario() -> dict[str, object]: ...
def fivebar_estimate(
    filter: str,
    formulation: str,
    t: NDArray[np.float64],
    z: NDArray[np.float64],
    u: NDArray[np.float64],
    x0: NDArray[np.float64],
    p0: NDArray[np.float64],
    q: NDArray[np.float64],
    r: NDArray[np.float64],
    alpha: float,
    beta: float,
    kappa: float,
    repair: str,
    from_first_measurement: bool,
    parameters: dict[str, float] | None = None,
) -> dict[str, object]: ...
