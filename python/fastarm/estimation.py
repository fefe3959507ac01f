"""State estimation from measurement logs: EKF and UKF on the five-bar robot.

The filters are the Rust core's (``crates/fastarm-core/src/estimate``); this module resolves
settings (every default is the paper's, (3.6)-(3.8) and 4.2), checks array shapes and packs
the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core, fivebar
from .errors import InputError
from .robot import Robot

__all__ = [
    "ROBOTS",
    "FILTERS",
    "FORMULATIONS",
    "MEASUREMENTS",
    "PAPER_MEASURED",
    "INITIALISATIONS",
    "REPAIR_POLICIES",
    "STUCK_AFTER",
    "STUCK_THRESHOLD",
    "EstimationResult",
    "estimate",
]

FILTER_DESCRIPTIONS: dict[str, str] = dict(_core.filters())
"""Every filter of the core's registry, by name, with one line on what it is."""
FILTERS = tuple(FILTER_DESCRIPTIONS)
"""The filters' names, from the core: ``ekf``, ``ukf`` (the paper's augmented UKF),
``ukf-additive``, ``iekf`` (iterated EKF), ``sr-ukf`` and ``sr-ukf-additive`` (the square-root
forms of both UKFs)."""
ROBOTS = tuple(dict.fromkeys(robot for robot, *_ in _core.formulations()))
"""The robots of the core's registry that the filters run on."""
STATES = {name: states for robot, name, states, _, _ in _core.formulations() if robot == "fivebar"}
"""The five-bar formulations, by name, with the size of their state."""
MEASUREMENTS = {name: count for robot, name, _, count, _ in _core.formulations() if robot == "fivebar"}
"""The five-bar formulations, by name, with the size of a measurement row."""
FORMULATIONS = tuple(STATES)
"""``paper``: the 12-state model (2.5); ``consistent``: 8 states, acceleration and jerk derived;
``encoders``: the consistent model measured by link and motor encoders and link velocities,
``z = (q_l1, q_l2, q_m1, q_m2, dq_l1, dq_l2)``."""
PAPER_MEASURED = tuple(name for name in FORMULATIONS if MEASUREMENTS[name] == len(fivebar.MEASUREMENT_COLUMNS))
"""The formulations that take the paper's measurements ``q_l1, q_l2, dq_l1, dq_l2``: the
paper scenario's reproduction and Monte Carlo compare these."""
INITIALISATIONS = tuple(_core.initialisations())
"""``paper`` (x0 as given) or ``first-measurement``."""
STUCK_AFTER, STUCK_THRESHOLD = _core.STUCK_DETECTION
"""A channel whose reading repeats exactly for ``STUCK_AFTER`` s while its last fused innovation
exceeds ``STUCK_THRESHOLD`` standard deviations is stuck, and not fused until it changes."""
REPAIR_POLICIES = tuple(_core.repair_policies())
"""What a filter does when a Cholesky factorisation fails: raise :class:`NumericalError`, add
a growing diagonal jitter, clamp the eigenvalues to a small positive floor, or take Higham's
nearest positive semi-definite matrix (plus the smallest shift Cholesky needs). Every repair
is counted in :attr:`EstimationResult.diagnostics`."""


@dataclass(frozen=True)
class EstimationResult:
    """Per-row estimates of a filter run.

    Attributes
    ----------
    t: (n,) row times.
    estimates: (n, 12) posterior means of :data:`fastarm.fivebar.QUANTITIES` (angles,
        velocities, link acceleration and jerk), whichever the formulation; for an arm, of its
        :attr:`fastarm.robot.Robot.output_names` (``names``).
    std: (n, 12) their posterior standard deviations.
    state: (n, 12 or 8) posterior state means; ``state_std`` their standard deviations.
    innovation: (n, m) measurement innovations (NaN where the measurement was missing), m the
        formulation's measurement count (:data:`MEASUREMENTS`).
    nis: (n,) normalised innovation squared (NaN where the update was skipped).
    stuck: (n, m) whether each measurement channel was found stuck at the row (and not fused).
    diagnostics: ``repairs`` (covariance repairs made), ``largest_correction`` (largest
        Frobenius norm of a repair), ``skipped_updates`` (rows without any usable measurement),
        ``rejected_components`` (outliers rejected by the gate), ``stuck_episodes``.
    settings: the resolved settings (filter, formulation, x0, P0, Q, R, alpha, beta, kappa, ...).
    """

    t: np.ndarray
    estimates: np.ndarray
    std: np.ndarray
    state: np.ndarray
    state_std: np.ndarray
    innovation: np.ndarray
    nis: np.ndarray
    stuck: np.ndarray
    diagnostics: dict
    settings: dict = field(repr=False)
    names: tuple[str, ...] = fivebar.QUANTITIES
    """The columns of ``estimates``: :data:`fastarm.fivebar.QUANTITIES`, or an arm's
    :attr:`fastarm.robot.Robot.output_names`."""

    def stuck_episodes(self, channels) -> list[tuple[str, float, float | None]]:
        """Each stuck episode as ``(channel, start, end)`` in s, ``end`` None if it lasts to the
        log's end; ``channels`` names the measurement columns."""
        episodes = []
        for i, name in enumerate(channels):
            flags = np.concatenate([[False], self.stuck[:, i], [False]])
            starts, ends = np.flatnonzero(~flags[:-1] & flags[1:]), np.flatnonzero(flags[:-1] & ~flags[1:])
            for a, b in zip(starts, ends, strict=True):
                episodes.append((name, float(self.t[a]), float(self.t[b]) if b < self.t.size else None))
        return sorted(episodes, key=lambda e: e[1])

    def estimate(self, name: str) -> np.ndarray:
        """The estimate of quantity ``name`` (e.g. ``"dddq_l1"``, or ``"ddq_<joint>"`` for an arm)."""
        if name not in self.names:
            raise InputError(f"no estimate named {name!r}; the estimates are: {', '.join(self.names)}")
        return self.estimates[:, self.names.index(name)]


def estimate(
    model: str | Robot = "fivebar",
    filter: str = "ukf",
    formulation: str | None = None,
    *,
    t,
    z,
    u=None,
    x0=None,
    init: str = "paper",
    P0=None,
    Q=None,
    R=None,
    Q_period: float | None = None,
    alpha: float | None = None,
    beta: float | None = None,
    kappa: float | None = None,
    repair: str = "jitter",
    gate: float | None = None,
    stuck_after: float | None = STUCK_AFTER,
    params: fivebar.ParameterSource = None,
    smooth: bool = False,
) -> EstimationResult:
    """Run a filter over a measurement log (and, with ``smooth``, the smoother back over it).

    Parameters
    ----------
    model: ``"fivebar"``, or an arm from its URDF (:func:`fastarm.robot.load`): rigid, or
        elastic with its elasticity table; its defaults are the rule of ``docs/rigid_body.md``
        (default settings), and ``z``, ``u`` follow its :attr:`~fastarm.robot.Robot.measurement_names`
        and :attr:`~fastarm.robot.Robot.input_names`.
    filter: one of :data:`FILTERS`.
    formulation: one of :data:`FORMULATIONS` (default ``consistent``); for an arm, its
        :attr:`~fastarm.robot.Robot.kind` (the default).
    t: (n,) strictly increasing row times in s. (x0, P0) describe the first row's time; the
        first row gets an update only, each later row one predict over its time step (RK4,
        input of the previous row held) and then an update.
    z: (n, 4) measurements ``q_l1, q_l2, dq_l1, dq_l2`` (``encoders``: (n, 6), ``q_l1, q_l2,
        q_m1, q_m2, dq_l1, dq_l2``); NaN marks a missing value (that
        component's update is skipped).
    u: (n, 2) or (2,) input torques; default the paper's constant (2, 5) (an arm: required,
        (n, dof) or (dof,)).
    x0: initial state (12 or 8 values); default the paper's x0 (3.6).
    init: ``"paper"`` (x0 as given) or ``"first-measurement"`` (x0 with the measured link
        angles and velocities replaced by the first row's, where present).
    P0, Q, R: covariances, as (k, k) matrices or (k,) diagonals; default the paper's (3.7),
        (3.8) (their first 8 entries for the consistent formulation); for an arm, R defaults to
        each measured channel's reading variance read from ``z`` itself
        (:func:`log_measurement_noise`).
    Q_period: the time in s that Q is the process noise of (default the paper's 14 ms step): a
        step of Δt adds ``Q Δt / Q_period``, so that rows dropped from a log or jittered stamps
        get the noise their time span carries.
    alpha, beta, kappa: unscented transform parameters; default the paper's 0.001, 2, 0.
    repair: one of :data:`REPAIR_POLICIES`.
    gate: innovation gate, a χ² threshold (1 degree of freedom) on each component's normalised
        innovation ν²/S; a component above it is rejected as an outlier and treated as missing
        (counted in ``diagnostics["rejected_components"]``). 25 rejects beyond 5 standard
        deviations. Default: no gate.
    stuck_after: a reading that repeats exactly for this long (s) while the filter's last
        innovation of it exceeds :data:`STUCK_THRESHOLD` standard deviations is stuck: not fused
        until it changes, flagged in ``stuck`` and counted; None: no detection.
    params: five-bar parameters, as for :func:`fastarm.fivebar.parameters`.
    smooth: after the forward pass, the Rauch–Tung–Striebel smoother back over the log (the
        EKF's with its exact Jacobians, the unscented RTS smoother for the UKFs): every
        estimate and standard deviation is then given the whole log, past and future rows;
        ``innovation`` and ``nis`` stay the forward pass's. See docs/estimation.md, smoothing.
    """
    engine, settings, (t, z, u), names = online(
        model,
        filter,
        formulation,
        t,
        z,
        u,
        x0,
        init,
        P0,
        Q,
        R,
        Q_period,
        alpha,
        beta,
        kappa,
        repair,
        gate,
        stuck_after,
        params,
    )
    settings["smooth"] = bool(smooth)
    out = engine.run(t, z, u, smooth=settings["smooth"])
    settings.update(engine.settings())
    return EstimationResult(
        t=t,
        estimates=out["outputs"],
        std=out["outputs_std"],
        state=out["state"],
        state_std=out["state_std"],
        innovation=out["innovation"],
        nis=out["nis"],
        stuck=(out["stuck"][:, None] >> np.arange(out["innovation"].shape[1], dtype=np.uint64)) & 1 == 1,
        diagnostics=out["diagnostics"],
        settings=settings,
        names=names,
    )


def online(
    model,
    filter,
    formulation,
    t,
    z,
    u,
    x0,
    init,
    P0,
    Q,
    R,
    Q_period,
    alpha,
    beta,
    kappa,
    repair,
    gate,
    stuck_after,
    params,
):
    """The core's estimator for these settings (as :func:`estimate` takes them), the resolved
    settings, the checked ``(t, z, u)`` and the names of the outputs; ``t`` may be None
    (settings only, for a log fed in batches: check each batch with :func:`check_rows`)."""
    goal = target(model, formulation)
    if R is None:
        R = log_measurement_noise(goal, z)
    settings, arrays = _resolve(goal, filter, x0, init, P0, Q, R, Q_period, alpha, beta, kappa, repair, gate, params)
    settings["stuck_after"] = None if stuck_after is None else float(stuck_after)
    stuck = None if stuck_after is None else (settings["stuck_after"], STUCK_THRESHOLD)
    engine = _core.OnlineEstimator(filter, goal.formulation, **arrays, stuck=stuck)
    rows = None if t is None else check_rows(goal, t, z, u)
    return engine, settings, rows, goal.outputs


@dataclass(frozen=True)
class Target:
    """What a filter runs on: the five-bar in a formulation, or an arm's model."""

    formulation: str
    states: int
    measurements: int
    inputs: int
    outputs: tuple[str, ...]
    robot: Robot | None = None

    @property
    def core_robot(self):
        """The core's robot to build the arm model from, or None for the five-bar."""
        return None if self.robot is None else self.robot._core


def target(model: str | Robot, formulation: str | None) -> Target:
    """The :class:`Target` of ``model`` (``"fivebar"`` or a :class:`~fastarm.robot.Robot`) in
    ``formulation`` (None: ``consistent``, or the arm's kind)."""
    if isinstance(model, Robot):
        if formulation not in (None, model.kind):
            raise InputError(f"formulation {formulation!r} for a {model.kind} arm: leave it out or give {model.kind!r}")
        return Target(
            model.kind,
            len(model.state_names),
            len(model.measurement_names),
            model.dof,
            tuple(model.output_names),
            model,
        )
    if model not in ROBOTS:
        raise InputError(f"unknown model {model!r}; known models: {', '.join(ROBOTS)}, or a fastarm.robot.Robot")
    formulation = "consistent" if formulation is None else formulation
    if formulation not in STATES:
        raise InputError(f"unknown formulation {formulation!r}; choose one of: {', '.join(FORMULATIONS)}")
    return Target(formulation, STATES[formulation], MEASUREMENTS[formulation], 2, fivebar.QUANTITIES)


def log_measurement_noise(goal: Target, z) -> np.ndarray | None:
    """An arm's default R with each measured channel's reading variance read from the log's
    own readings ``z`` (the rounding of its quantisation step, or the noise of its third
    differences; docs/rigid_body.md, default settings), or None: for the five-bar (the paper's
    R), without a log, or when ``z`` is not the arm's measurements (``check_rows`` says why)."""
    if goal.robot is None or z is None:
        return None
    try:
        readings = np.ascontiguousarray(z, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if readings.ndim != 2 or readings.shape[1] != goal.measurements:
        return None
    return goal.robot._core.measurement_noise(readings)


def check_rows(goal: Target, t, z, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, z, u)`` checked and converted for ``goal`` (``u`` None: the paper's input, for the
    five-bar only)."""
    t = _array("t", t, ndim=1)
    if t.size == 0:
        raise InputError("t is empty: at least one row is needed")
    return t, _array("z", z, shape=(t.size, goal.measurements)), _inputs(u, t.size, goal)


def _resolve(goal: Target, filter, x0, init, P0, Q, R, Q_period, alpha, beta, kappa, repair, gate, params):
    """The settings of a run with every default resolved, and the checked settings the core's
    ``OnlineEstimator`` and ``tune`` take."""
    n_states = goal.states
    default_alpha, default_beta, default_kappa = _core.UNSCENTED_SCALING
    settings: dict[str, Any] = {
        "filter": filter,
        "formulation": goal.formulation,
        "init": init,
        "alpha": default_alpha if alpha is None else float(alpha),
        "beta": default_beta if beta is None else float(beta),
        "kappa": default_kappa if kappa is None else float(kappa),
        "repair": repair,
        "gate": None if gate is None else float(gate),
        "parameters": fivebar.parameters(params) if goal.robot is None else None,
    }
    if goal.robot is not None:
        settings["robot"] = goal.robot.name
    arrays = {
        "x0": None if x0 is None else _array("x0", x0, shape=(n_states,)),
        "p0": _covariance("P0", P0, n_states),
        "q": _covariance("Q", Q, n_states),
        "r": _covariance("R", R, goal.measurements),
        "q_period": None if Q_period is None else float(Q_period),
        "alpha": settings["alpha"],
        "beta": settings["beta"],
        "kappa": settings["kappa"],
        "repair": repair,
        "initialisation": init,
        "gate": settings["gate"],
        "parameters": settings["parameters"],
        "robot": goal.core_robot,
    }
    return settings, arrays


def _array(name: str, value, ndim: int | None = None, shape: tuple | None = None) -> np.ndarray:
    if np.iscomplexobj(value):
        raise InputError(f"{name} must be real numbers, found complex values (pass value.real if that is meant)")
    try:
        array = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers") from None
    if ndim is not None and array.ndim != ndim:
        raise InputError(f"{name} must be {ndim}-dimensional, found shape {array.shape}")
    if shape is not None and array.shape != shape:
        raise InputError(f"{name} must have shape {shape}, found {array.shape}")
    return array


def _inputs(u, n: int, goal: Target) -> np.ndarray:
    k = goal.inputs
    if u is None:
        if goal.robot is not None:
            raise InputError(f"u is required for an arm: the applied torques, shape ({n}, {k}) or ({k},)")
        u = fivebar.PAPER["input"]
    array = _array("u", u)
    if array.shape == (k,):
        array = np.tile(array, (n, 1))
    if array.shape != (n, k):
        raise InputError(f"u must have shape ({k},) or ({n}, {k}), found {array.shape}")
    if not np.all(np.isfinite(array)):
        row = int(np.argwhere(~np.isfinite(array))[0, 0])
        raise InputError(f"u has a non-finite value at row {row}")
    return array


def _covariance(name: str, value, size: int) -> np.ndarray | None:
    """``value`` as a (size, size) matrix (a (size,) diagonal is expanded), or None for the
    formulation's default."""
    if value is None:
        return None
    array = _array(name, value)
    if array.shape == (size,):
        return np.diag(array)
    if array.shape != (size, size):
        raise InputError(f"{name} must have shape ({size}, {size}) or ({size},), found {array.shape}")
    return array
