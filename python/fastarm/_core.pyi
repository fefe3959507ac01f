# Type stubs of the private extension module (crates/fastarm-py); use the public API instead.
# Without docstrings: the Rust functions carry them. Checked against the compiled module by
# `python -m mypy.stubtest fastarm._core` (`make lint`). Results whose keys the Python side
# reads one by one are TypedDicts; results that it passes on, pops from or indexes by a
# computed key are `dict[str, Any]` (their keys are documented in crates/fastarm-py and in the
# public wrappers).

from collections.abc import Sequence
from typing import Any, TypedDict, final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "__version__",
    "MAX_SAMPLES",
    "fivebar_parameter_table",
    "fivebar_parameters",
    "fivebar_constants",
    "fivebar_dynamics",
    "fivebar_energy",
    "fivebar_simulate",
    "fivebar_paper_scenario",
    "fivebar_controllers",
    "fivebar_state_sources",
    "fivebar_control",
    "fivebar_control_study",
    "fivebar_derivative_benchmark",
    "fivebar_excitation",
    "fivebar_excitation_defaults",
    "fivebar_identification_study",
    "fivebar_identify",
    "fivebar_predict_torque",
    "par2_combinations",
    "par2_identify",
    "par2_predict_torque",
    "identification_methods",
    "identification_sensor_sets",
    "filters",
    "formulations",
    "repair_policies",
    "initialisations",
    "OnlineEstimator",
    "tune",
    "noise_structures",
    "UNSCENTED_SCALING",
    "STUCK_DETECTION",
    "par2_parameter_table",
    "par2_parameters",
    "par2_trajectory_defaults",
    "par2_trajectory",
    "par2_pose",
    "par2_closed_loop",
    "par2_calibrate",
    "par2_adaptation_study",
    "par2_envelope",
    "par2_controllers",
    "par2_velocity_sources",
    "FiveBarMonteCarlo",
    "MonteCarloChunk",
    "Robot",
]

__version__: str
MAX_SAMPLES: int
UNSCENTED_SCALING: tuple[float, float, float]
STUCK_DETECTION: tuple[float, float]

# Five-bar -------------------------------------------------------------------------------------

class _Simulation(TypedDict):
    states: NDArray[np.float64]
    derivatives: NDArray[np.float64]
    measurements: NDArray[np.float64]

class _Estimate(TypedDict):
    state: NDArray[np.float64]
    state_std: NDArray[np.float64]
    outputs: NDArray[np.float64]
    outputs_std: NDArray[np.float64]
    innovation: NDArray[np.float64]
    nis: NDArray[np.float64]
    stuck: NDArray[np.uint32]
    # repairs, skipped_updates, rejected_components, gate_reopenings and the three
    # *_covariance_repairs are counts; largest_correction is a float.
    diagnostics: dict[str, int | float]
    # x0, P0, Q, R as the filter ran with them.
    settings: dict[str, NDArray[np.float64]]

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
) -> _Simulation: ...
def fivebar_paper_scenario() -> dict[str, Any]: ...

# Five-bar tracking control -------------------------------------------------------------------

def fivebar_controllers() -> list[str]: ...
def fivebar_state_sources() -> list[str]: ...
def fivebar_control(
    controller: str, states: str, settings: dict[str, Any], parameters: dict[str, float] | None = None
) -> dict[str, Any]: ...
def fivebar_control_study(
    pairings: list[tuple[str, str]], runs: int, settings: dict[str, Any], parameters: dict[str, float] | None = None
) -> list[dict[str, Any]]: ...
def fivebar_derivative_benchmark(
    sources: list[str], settings: dict[str, Any], parameters: dict[str, float] | None = None
) -> list[dict[str, Any]]: ...
def fivebar_excitation(
    settings: dict[str, Any], dt: float, parameters: dict[str, float] | None = None
) -> dict[str, Any]: ...
def fivebar_excitation_defaults() -> dict[str, Any]: ...
def fivebar_identification_study(
    settings: dict[str, Any],
    sensors: str,
    methods: list[str],
    runs: int,
    cutoff: float | None = None,
    parameters: dict[str, float] | None = None,
) -> list[dict[str, Any]]: ...

# Identification ----------------------------------------------------------------------------------

def identification_methods() -> list[str]: ...
def identification_sensor_sets() -> list[str]: ...
def fivebar_identify(
    t: NDArray[np.float64],
    link: NDArray[np.float64],
    motor: NDArray[np.float64] | None,
    torque: NDArray[np.float64],
    sensors: str,
    method: str,
    cutoff: float | None,
    gravity: float,
) -> dict[str, Any]: ...
def par2_identify(
    t: NDArray[np.float64],
    angles: NDArray[np.float64],
    torque: NDArray[np.float64],
    method: str,
    cutoff: float | None,
    parameters: dict[str, float] | None = None,
) -> dict[str, Any]: ...
def par2_combinations(parameters: dict[str, float] | None = None) -> dict[str, float]: ...
def par2_predict_torque(
    t: NDArray[np.float64],
    angles: NDArray[np.float64],
    torque: NDArray[np.float64],
    values: NDArray[np.float64],
    cutoff: float | None,
    parameters: dict[str, float] | None = None,
) -> dict[str, Any]: ...
def fivebar_predict_torque(
    t: NDArray[np.float64],
    link: NDArray[np.float64],
    motor: NDArray[np.float64] | None,
    torque: NDArray[np.float64],
    values: NDArray[np.float64],
    cutoff: float | None,
    gravity: float,
) -> dict[str, Any]: ...

# Estimation: the registry and the batch run ----------------------------------------------------

def filters() -> list[tuple[str, str]]: ...
def formulations() -> list[tuple[str, str, int, int, str]]: ...
def repair_policies() -> list[str]: ...
def initialisations() -> list[str]: ...
def noise_structures() -> list[str]: ...

@final
class OnlineEstimator:
    def __new__(
        cls,
        filter: str,
        formulation: str,
        *,
        x0: NDArray[np.float64] | None = None,
        p0: NDArray[np.float64] | None = None,
        q: NDArray[np.float64] | None = None,
        r: NDArray[np.float64] | None = None,
        q_period: float | None = None,
        alpha: float,
        beta: float,
        kappa: float,
        repair: str,
        initialisation: str,
        gate: float | None = None,
        stuck: tuple[float, float] | None = None,
        parameters: dict[str, float] | None = None,
        robot: Robot | None = None,
    ) -> OnlineEstimator: ...
    def run(
        self, t: NDArray[np.float64], z: NDArray[np.float64], u: NDArray[np.float64], *, smooth: bool = False
    ) -> _Estimate: ...
    def settings(self) -> dict[str, Any]: ...
    def record(self, on: bool) -> None: ...
    def drain_recorded(self) -> NDArray[np.float64]: ...
    def smooth_segment(
        self,
        forward: NDArray[np.float64],
        first_row: int,
        next_forward: NDArray[np.float64] | None = None,
        next_smoothed: NDArray[np.float64] | None = None,
    ) -> dict[str, Any]: ...

def tune(
    filter: str,
    formulation: str,
    t: NDArray[np.float64],
    z: NDArray[np.float64],
    u: NDArray[np.float64],
    *,
    structure: str,
    x0: NDArray[np.float64] | None = None,
    p0: NDArray[np.float64] | None = None,
    q: NDArray[np.float64] | None = None,
    r: NDArray[np.float64] | None = None,
    q_period: float | None = None,
    alpha: float,
    beta: float,
    kappa: float,
    repair: str,
    initialisation: str,
    gate: float | None = None,
    stuck: tuple[float, float] | None = None,
    parameters: dict[str, float] | None = None,
    robot: Robot | None = None,
    max_evaluations: int,
    tolerance: float,
) -> dict[str, Any]: ...

# Five-bar Monte Carlo -------------------------------------------------------------------------

class _Nees(TypedDict):
    mean: float
    p05: float
    p50: float
    p95: float
    inside_95: float
    interval_95: tuple[float, float]

class _CaseSummary(TypedDict):
    filter: str
    formulation: str
    states: int
    rmse: dict[str, NDArray[np.float64]]
    nees: _Nees
    repairs: int

class _Summary(TypedDict):
    runs: int
    seed: int
    rows: int
    evaluated_rows: int
    cases: list[_CaseSummary]

@final
class MonteCarloChunk:
    @property
    def start(self) -> int: ...
    @property
    def end(self) -> int: ...
    def seeds(self) -> NDArray[np.uint64]: ...
    def rmse(self) -> NDArray[np.float64]: ...
    def nees_mean(self) -> NDArray[np.float64]: ...
    def nees_inside(self) -> NDArray[np.float64]: ...
    def repairs(self) -> NDArray[np.float64]: ...
    def __len__(self) -> int: ...

@final
class FiveBarMonteCarlo:
    def __new__(
        cls, filters: list[str], formulations: list[str], seed: int, parameters: dict[str, float] | None = None
    ) -> FiveBarMonteCarlo: ...
    @property
    def cases(self) -> list[tuple[str, str]]: ...
    @property
    def seed(self) -> int: ...
    @property
    def rows(self) -> tuple[int, int]: ...
    def run_chunk(self, start: int, end: int) -> MonteCarloChunk: ...
    def summarise(self, chunks: list[MonteCarloChunk]) -> _Summary: ...

# PAR2 -----------------------------------------------------------------------------------------

def par2_parameter_table() -> list[tuple[str, str, str, float]]: ...
def par2_parameters(toml_text: str | None = None, overrides: dict[str, float] | None = None) -> dict[str, float]: ...
def par2_trajectory_defaults() -> dict[str, Any]: ...
def par2_trajectory(
    start: Sequence[float],
    end: Sequence[float],
    max_velocity: float,
    max_acceleration: float,
    max_jerk: float,
    period: float,
    cycles: int,
    dt: float,
    parameters: dict[str, float] | None = None,
) -> dict[str, Any]: ...
def par2_pose(q1: float, q2: float, parameters: dict[str, float] | None = None) -> list[list[float]]: ...
def par2_closed_loop(
    controller: str,
    velocity: str = "model-based",
    cycles: int = 3,
    adaptation_gain: float | None = None,
    parameter_bound: float | None = None,
    observer_initial_error: Sequence[float] | None = None,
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
) -> dict[str, Any]: ...
def par2_calibrate(parameters: dict[str, float] | None = None) -> dict[str, Any]: ...
def par2_adaptation_study(parameters: dict[str, float] | None = None) -> dict[str, Any]: ...
def par2_envelope() -> tuple[float, float, float]: ...
def par2_controllers() -> list[tuple[str, str]]: ...
def par2_velocity_sources() -> list[str]: ...

# Serial arms from URDF -------------------------------------------------------------------------

@final
class Robot:
    def __new__(
        cls,
        urdf: str,
        file: str,
        *,
        tip: str | None = None,
        locked: list[tuple[str, float]] | None = None,
        gravity: tuple[float, float, float] | None = None,
        elasticity: str | None = None,
        elasticity_file: str = "elasticity",
    ) -> Robot: ...
    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def dof(self) -> int: ...
    @property
    def links(self) -> tuple[str, str]: ...
    @property
    def locked(self) -> list[tuple[str, float]]: ...
    @property
    def gravity(self) -> tuple[float, float, float]: ...
    @property
    def elastic(self) -> bool: ...
    def elasticity(self) -> dict[str, dict[str, float]] | None: ...
    @property
    def kind(self) -> str: ...
    def substeps(self, dt: float) -> int: ...
    def measurement_noise(self, measurements: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def quantities(self) -> dict[str, list[str]]: ...
    def simulate(
        self,
        *,
        duration: float,
        period: float,
        bandwidth: float,
        seed: int,
        link_counts: float | None,
        motor_counts: float | None,
        velocity_std: float | None = None,
        torque_std: float | None = None,
        reference: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
    ) -> tuple[list[str], NDArray[np.float64]]: ...
    def inverse_dynamics(
        self, q: NDArray[np.float64], dq: NDArray[np.float64], ddq: NDArray[np.float64]
    ) -> NDArray[np.float64]: ...
    def forward_dynamics(
        self, q: NDArray[np.float64], dq: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> NDArray[np.float64]: ...
    def gravity_torque(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def mass_matrix(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...
