"""Type stubs of the private extension module (crates/fastarm-py). Use the public API instead."""

import numpy as np
from numpy.typing import NDArray

__version__: str
MAX_SAMPLES: int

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
    gate: float | None = None,
    parameters: dict[str, float] | None = None,
) -> dict[str, object]: ...

class MonteCarloChunk:
    """Per-run results of runs [start, end) of a :class:`FiveBarMonteCarlo` study."""

    start: int
    end: int
    def seeds(self) -> NDArray[np.uint64]: ...
    def rmse(self) -> NDArray[np.float64]: ...
    def nees_mean(self) -> NDArray[np.float64]: ...
    def nees_inside(self) -> NDArray[np.float64]: ...
    def repairs(self) -> NDArray[np.float64]: ...
    def __len__(self) -> int: ...

class FiveBarMonteCarlo:
    """A Monte Carlo study of the five-bar paper scenario (run i: noise seed ``seed + i``)."""

    def __init__(
        self, filters: list[str], formulations: list[str], seed: int, parameters: dict[str, float] | None = None
    ) -> None: ...
    @property
    def cases(self) -> list[tuple[str, str]]: ...
    @property
    def seed(self) -> int: ...
    @property
    def rows(self) -> tuple[int, int]: ...
    def run_chunk(self, start: int, end: int) -> MonteCarloChunk: ...
    def summarise(self, chunks: list[MonteCarloChunk]) -> dict[str, object]: ...

def par2_closed_loop(
    controller: str,
    velocity: str = "model-based",
    cycles: int = 3,
    adaptation_gain: float | None = None,
    parameter_bound: float | None = None,
    observer_initial_error: list[float] | None = None,
    position_noise: float | None = None,
    seed: int = 0,
    parameters: dict[str, float] | None = None,
    *,
    max_acceleration: float | None = None,
    max_velocity: float | None = None,
    period: float | None = None,
    encoder_counts: float | None = None,
    observer_epsilon: float | None = None,
    nominal_scale: float | None = None,
    kp: float | None = None,
    kd: float | None = None,
    feedback_gain: float | None = None,
) -> dict[str, object]: ...
