"""Side-by-side benchmark of fastarm's filters against FilterPy and dynamax, on one problem.

The problem: the five-bar paper scenario (seed 1), 714 steps of 14 ms, the paper's 12-state
formulation and settings (x0 (3.6), P0 (3.7), Q and R (3.8), alpha = 0.001, beta = 2,
kappa = 0). Every implementation runs the same convention as fastarm: (x0, P0) describe the
first row's time; the first row gets an update only, each later row a predict over its time
step (one RK4 step, the previous row's input held) and then an update.

- fastarm: ``fastarm.estimate(..., formulation="paper")``, EKF and additive UKF, called from
  Python; per step = whole run / steps.
- FilterPy: ``ExtendedKalmanFilter`` whose ``predict_x`` is the RK4 map and whose ``F`` is the
  RK4 map's exact Jacobian (the hand-derived Jacobian of (2.5) chained through the four RK4
  stages, checked against complex-step differentiation; fastarm uses automatic
  differentiation), Joseph update as FilterPy has it; ``UnscentedKalmanFilter``
  with ``MerweScaledSigmaPoints(12, alpha=0.001, beta=2, kappa=0)``, ``fx`` one RK4 step and
  ``hx`` the selection of x1, x2, x5, x6. FilterPy's UKF draws its update sigma points only
  in ``predict``, so before the first update (which has no predict before it) they are drawn
  from (x0, P0) by hand.
- dynamax: ``extended_kalman_filter`` and ``unscented_kalman_filter`` of
  ``dynamax.nonlinear_gaussian_ssm``, float64 (``jax_enable_x64``), jit-compiled, the
  compilation excluded by a first call. dynamax conditions on the first emission with the
  initial mean as prior (fastarm's convention) but predicts step t -> t+1 with
  ``inputs[t + 1]``; the inputs are therefore shifted by one row, and carry the time step.
  Its ``psd_solve`` adds ``1e-9 I`` to every innovation covariance before solving (fastarm and
  FilterPy do not): dynamax is timed as shipped, and the JSON also gives its deviation with
  that boost set to 0, which shows that the boost is the whole difference.

Each implementation is timed as a whole run, after one warm-up run, ``repeats`` times; the
figure is the median, in microseconds per step. Agreement: the largest deviation of a peer's
posterior state means from fastarm's, relative per state component to the largest magnitude
of that component over the run, must be at most 1e-8 (EKF) and 1e-5 (UKF). The filters are
named as in fastarm: ``ekf`` and ``ukf-additive`` (the paper's augmented UKF, ``ukf``, has no
counterpart in the peers).

FilterPy and dynamax are a benchmark-only extra (``pip install .[bench]``); a peer that is
not installed is skipped and the reason recorded. Every ``make test`` checks the agreement
without them, against the peers' estimates recorded by ``tests/fixtures/generate_peer_fixtures.py``
(``tests/test_peer_filterpy.py``, ``tests/test_peer_dynamax.py``).
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata

import numpy as np

from . import __version__, fivebar
from .errors import InputError
from .estimation import FILTER_DESCRIPTIONS, estimate

__all__ = ["PEERS", "FILTERS", "ALL_FILTERS", "TOLERANCES", "STEPS", "Problem", "paper_problem", "run", "add_command"]

PEERS = ("filterpy", "dynamax")
FILTERS = ("ekf", "ukf-additive")
"""fastarm's filters that both peers have, by their fastarm names: the EKF and the additive UKF
(the paper's augmented UKF, fastarm's ``ukf``, has no counterpart in the peers)."""
ALL_FILTERS = tuple(FILTER_DESCRIPTIONS)
"""Every fastarm filter: all are timed, the peers on :data:`FILTERS` only."""
TOLERANCES = {"ekf": 1e-8, "ukf-additive": 1e-5}
"""Largest relative deviation of a peer's state means from fastarm's."""
STEPS = 714
"""Filter steps of the paper scenario: 10 s of 14 ms, 715 rows."""
_MEASURED = np.array([0, 1, 4, 5])
"""States measured: link angles and link velocities (3.5)."""


@dataclass(frozen=True)
class Problem:
    """One filtering problem, as arrays every implementation takes."""

    t: np.ndarray
    z: np.ndarray
    u: np.ndarray
    x0: np.ndarray
    P0: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    alpha: float
    beta: float
    kappa: float
    parameters: dict

    @property
    def steps(self) -> int:
        return len(self.t) - 1


def paper_problem(steps: int = STEPS, seed: int = 1) -> Problem:
    """The five-bar paper scenario with noise seed ``seed``, its first ``steps + 1`` rows."""
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= STEPS:
        raise InputError(f"steps = {steps!r}: must be an integer from 1 to {STEPS}")
    sim = fivebar.simulate(seed=seed)
    rows = slice(0, steps + 1)
    paper = fivebar.PAPER
    return Problem(
        t=sim.t[rows].copy(),
        z=np.ascontiguousarray(sim.measurements[rows]),
        u=np.ascontiguousarray(sim.inputs[rows]),
        x0=np.array(paper["initial_state"], dtype=float),
        P0=np.diag(paper["initial_covariance_diagonal"]),
        Q=np.diag(paper["process_noise_diagonal"]),
        R=np.diag(paper["measurement_noise_diagonal"]),
        alpha=paper["alpha"],
        beta=paper["beta"],
        kappa=paper["kappa"],
        parameters=sim.parameters,
    )


class _PaperModel:
    """The paper's 12-state model (2.5) and its RK4 map, for NumPy or jax.numpy arrays of shape
    (..., 12), from the same parameters and derived constants as fastarm's model."""

    def __init__(self, parameters: dict, xp=np):
        constants = fivebar.constants(parameters)
        g = parameters["g"]
        self.xp = xp
        self.d = (constants["d11"], constants["d22"])
        self.gc = (g * constants["c1"], g * constants["c2"])
        self.k = (parameters["K1"], parameters["K2"])
        self.j = (parameters["J1"], parameters["J2"])
        self.b = (parameters["B1"], parameters["B2"])

    def rhs(self, x, u):
        xp = self.xp
        (d1, d2), (gc1, gc2), (k1, k2), (j1, j2), (b1, b2) = self.d, self.gc, self.k, self.j, self.b
        ql1, ql2, qm1, qm2, dql1, dql2, dqm1, dqm2 = (x[..., i] for i in range(8))
        a1 = (-(xp.cos(ql1) * gc1) - (ql1 - qm1) * k1) / d1
        a2 = (-(xp.cos(ql2) * gc2) - (ql2 - qm2) * k2) / d2
        am1 = (-(dqm1 * b1) - (qm1 - ql1) * k1 + u[0]) / j1
        am2 = (-(dqm2 * b2) - (qm2 - ql2) * k2 + u[1]) / j2
        jerk1 = (dql1 * xp.sin(ql1) * gc1 - (dql1 - dqm1) * k1) / d1
        jerk2 = (dql2 * xp.sin(ql2) * gc2 - (dql2 - dqm2) * k2) / d2
        snap1 = (a1 * xp.sin(ql1) * gc1 + dql1 * dql1 * xp.cos(ql1) * gc1 - (a1 - am1) * k1) / d1
        snap2 = (a2 * xp.sin(ql2) * gc2 + dql2 * dql2 * xp.cos(ql2) * gc2 - (a2 - am2) * k2) / d2
        return xp.stack([dql1, dql2, dqm1, dqm2, a1, a2, am1, am2, jerk1, jerk2, snap1, snap2], axis=-1)

    def rk4(self, x, u, h):
        k1 = self.rhs(x, u)
        k2 = self.rhs(x + k1 * (0.5 * h), u)
        k3 = self.rhs(x + k2 * (0.5 * h), u)
        k4 = self.rhs(x + k3 * h, u)
        return x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)

    def rk4_jacobian_complex_step(self, x, u, h, step: float = 1e-30):
        """Jacobian of the RK4 map by complex step: all 12 columns in one batched evaluation
        (exact to rounding; a check of :meth:`_FastPaperModel.rk4_jacobian`)."""
        probes = x.astype(complex) + 1j * step * np.eye(len(x))
        return self.rk4(probes, u, h).imag.T / step


class _FastPaperModel:
    """The same model for one NumPy state of shape (12,), written for speed in plain Python
    (``math`` on floats, no small-array NumPy calls), with the hand-derived Jacobian of the
    right-hand side and, by the chain rule through the four stages, the exact Jacobian of the
    RK4 map. This is the user code FilterPy calls; a slow model would be timed as FilterPy's."""

    def __init__(self, parameters: dict):
        reference = _PaperModel(parameters)
        self.joints = tuple(zip(reference.d, reference.gc, reference.k, reference.j, reference.b, strict=True))

    def rhs(self, x: np.ndarray, u) -> np.ndarray:
        ql1, ql2, qm1, qm2, dql1, dql2, dqm1, dqm2 = x[:8].tolist()
        out = [dql1, dql2, dqm1, dqm2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for i, (ql, qm, dql, dqm) in enumerate(((ql1, qm1, dql1, dqm1), (ql2, qm2, dql2, dqm2))):
            d, gc, k, j, b = self.joints[i]
            cos, sin = math.cos(ql), math.sin(ql)
            a = (-(cos * gc) - (ql - qm) * k) / d
            am = (-(dqm * b) - (qm - ql) * k + float(u[i])) / j
            out[4 + i], out[6 + i] = a, am
            out[8 + i] = (dql * sin * gc - (dql - dqm) * k) / d
            out[10 + i] = (a * sin * gc + dql * dql * cos * gc - (a - am) * k) / d
        return np.array(out)

    def rhs_jacobian(self, x: np.ndarray, u) -> np.ndarray:
        """d rhs / d x, hand-derived from (2.5); x9..x12 never feed back."""
        jac = np.zeros((12, 12))
        values = x[:8].tolist()
        for i in range(2):
            d, gc, k, j, b = self.joints[i]
            ql, qm, dql = values[i], values[2 + i], values[4 + i]
            cos, sin = math.cos(ql), math.sin(ql)
            a = (-(cos * gc) - (ql - qm) * k) / d
            a_ql, a_qm = (sin * gc - k) / d, k / d
            am_ql, am_qm, am_dqm = k / j, -k / j, -b / j
            q, m, v, w = i, 2 + i, 4 + i, 6 + i
            jac[i, v] = jac[2 + i, w] = 1.0
            jac[4 + i, q], jac[4 + i, m] = a_ql, a_qm
            jac[6 + i, q], jac[6 + i, m], jac[6 + i, w] = am_ql, am_qm, am_dqm
            jac[8 + i, q] = dql * cos * gc / d
            jac[8 + i, v] = (sin * gc - k) / d
            jac[8 + i, w] = k / d
            jac[10 + i, q] = (a_ql * sin * gc + a * cos * gc - dql * dql * sin * gc - (a_ql - am_ql) * k) / d
            jac[10 + i, m] = (a_qm * sin * gc - (a_qm - am_qm) * k) / d
            jac[10 + i, v] = 2.0 * dql * cos * gc / d
            jac[10 + i, w] = am_dqm * k / d
        return jac

    def rk4(self, x: np.ndarray, u, h: float) -> np.ndarray:
        k1 = self.rhs(x, u)
        k2 = self.rhs(x + k1 * (0.5 * h), u)
        k3 = self.rhs(x + k2 * (0.5 * h), u)
        k4 = self.rhs(x + k3 * h, u)
        return x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)

    def rk4_jacobian(self, x: np.ndarray, u, h: float) -> np.ndarray:
        """Exact Jacobian of the RK4 map: each stage's Jacobian by the chain rule."""
        eye = np.eye(12)
        k1 = self.rhs(x, u)
        j1 = self.rhs_jacobian(x, u)
        x2 = x + k1 * (0.5 * h)
        k2, j2 = self.rhs(x2, u), self.rhs_jacobian(x2, u) @ (eye + j1 * (0.5 * h))
        x3 = x + k2 * (0.5 * h)
        k3, j3 = self.rhs(x3, u), self.rhs_jacobian(x3, u) @ (eye + j2 * (0.5 * h))
        x4 = x + k3 * h
        j4 = self.rhs_jacobian(x4, u) @ (eye + j3 * h)
        return eye + (j1 + (j2 + j3) * 2.0 + j4) * (h / 6.0)


@dataclass(frozen=True)
class _Timing:
    us_per_step: float
    repeats_us_per_step: list[float]
    cpu_us_per_step: float
    states: np.ndarray

    def entry(self) -> dict:
        return {
            "us_per_step": self.us_per_step,
            "repeats_us_per_step": self.repeats_us_per_step,
            "cpu_us_per_step": self.cpu_us_per_step,
        }


def _time(run_once: Callable[[], np.ndarray], repeats: int, steps: int) -> _Timing:
    """One warm-up call, then ``repeats`` timed calls; each returns the (rows, 12) state means.
    Wall time per step (median), and the process's CPU time per step (median; all threads)."""
    states = np.asarray(run_once())
    wall, cpu = [], []
    for _ in range(repeats):
        started, started_cpu = time.perf_counter(), time.process_time()
        run_once()
        wall.append((time.perf_counter() - started) / steps * 1e6)
        cpu.append((time.process_time() - started_cpu) / steps * 1e6)
    return _Timing(statistics.median(wall), wall, statistics.median(cpu), states)


# fastarm --------------------------------------------------------------------------------------


def _fastarm(problem: Problem, name: str) -> Callable[[], np.ndarray]:
    def once() -> np.ndarray:
        return estimate(
            "fivebar",
            name,
            "paper",
            t=problem.t,
            z=problem.z,
            u=problem.u,
            x0=problem.x0,
            P0=problem.P0,
            Q=problem.Q,
            R=problem.R,
            alpha=problem.alpha,
            beta=problem.beta,
            kappa=problem.kappa,
            params=problem.parameters,
        ).state

    return once


# FilterPy -------------------------------------------------------------------------------------


def _filterpy(problem: Problem, name: str) -> Callable[[], np.ndarray]:
    from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

    model = _FastPaperModel(problem.parameters)
    H = np.zeros((4, 12))
    H[np.arange(4), _MEASURED] = 1.0

    class RungeKuttaExtendedKalmanFilter(ExtendedKalmanFilter):
        """FilterPy's EKF with the RK4 map as ``predict_x``; ``F`` is set before each predict."""

        step = 0.0
        x: np.ndarray  # set by ExtendedKalmanFilter.__init__ (FilterPy has no type information)

        def predict_x(self, u=0):
            self.x = model.rk4(self.x, u, self.step)

    def h_jacobian(x):
        return H

    def hx(x):
        return x[_MEASURED]

    def fx(x, dt, u):
        return model.rk4(x, u, dt)

    def once_ekf() -> np.ndarray:
        f = RungeKuttaExtendedKalmanFilter(dim_x=12, dim_z=4)
        f.x, f.P, f.Q, f.R = problem.x0.copy(), problem.P0.copy(), problem.Q.copy(), problem.R.copy()
        means = np.empty((len(problem.t), 12))
        for k in range(len(problem.t)):
            if k:
                f.step = problem.t[k] - problem.t[k - 1]
                f.F = model.rk4_jacobian(f.x, problem.u[k - 1], f.step)
                f.predict(u=problem.u[k - 1])
            f.update(problem.z[k], h_jacobian, hx)
            means[k] = f.x
        return means

    def once_ukf() -> np.ndarray:
        points = MerweScaledSigmaPoints(12, alpha=problem.alpha, beta=problem.beta, kappa=problem.kappa)
        f = UnscentedKalmanFilter(dim_x=12, dim_z=4, dt=problem.t[1] - problem.t[0], hx=hx, fx=fx, points=points)
        f.x, f.P, f.Q, f.R = problem.x0.copy(), problem.P0.copy(), problem.Q.copy(), problem.R.copy()
        # FilterPy draws the update's sigma points in predict; the first update has none before it.
        f.sigmas_f = points.sigma_points(f.x, f.P)
        means = np.empty((len(problem.t), 12))
        for k in range(len(problem.t)):
            if k:
                f.predict(dt=problem.t[k] - problem.t[k - 1], u=problem.u[k - 1])
            f.update(problem.z[k])
            means[k] = f.x
        return means

    return once_ekf if name == "ekf" else once_ukf


# dynamax --------------------------------------------------------------------------------------


def _dynamax(problem: Problem, name: str, diagonal_boost: float | None = None) -> Callable[[], np.ndarray]:
    """dynamax's filter, jit-compiled. ``diagonal_boost``: if given, replaces the ``1e-9 I``
    that dynamax's ``psd_solve`` adds to every innovation covariance it solves with (used only
    to show where the remaining deviation from fastarm comes from; the timing uses dynamax as
    shipped)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from dynamax.nonlinear_gaussian_ssm import (
        ParamsNLGSSM,
        UKFHyperParams,
        extended_kalman_filter,
        unscented_kalman_filter,
    )

    model = _PaperModel(problem.parameters, xp=jnp)
    # Row t's input predicts t -> t+1 in dynamax; fastarm predicts k-1 -> k with u[k-1] over
    # t[k] - t[k-1]. Shift by one row and carry the step: inputs[k] = (u[k-1], t[k] - t[k-1]).
    steps = np.diff(problem.t)
    shifted = np.column_stack([np.vstack([problem.u[:1], problem.u[:-1]]), np.concatenate([steps[:1], steps])])
    params = ParamsNLGSSM(
        initial_mean=jnp.asarray(problem.x0),
        initial_covariance=jnp.asarray(problem.P0),
        dynamics_function=lambda x, inp: model.rk4(x, inp[:2], inp[2]),
        dynamics_covariance=jnp.asarray(problem.Q),
        emission_function=lambda x, inp: x[_MEASURED],
        emission_covariance=jnp.asarray(problem.R),
    )
    fields = ["filtered_means", "filtered_covariances"]
    if name == "ekf":

        def filtered(emissions, inputs):
            return extended_kalman_filter(params, emissions, inputs, output_fields=fields).filtered_means
    else:
        hyper = UKFHyperParams(alpha=problem.alpha, beta=problem.beta, kappa=problem.kappa)

        def filtered(emissions, inputs):
            return unscented_kalman_filter(params, emissions, hyper, inputs, output_fields=fields).filtered_means

    compiled = jax.jit(filtered)
    emissions, inputs = jnp.asarray(problem.z), jnp.asarray(shifted)
    with _psd_solve_boost(diagonal_boost):
        compiled(emissions, inputs).block_until_ready()  # trace and compile outside the timing

    def once() -> np.ndarray:
        return np.asarray(compiled(emissions, inputs).block_until_ready())

    return once


@contextlib.contextmanager
def _psd_solve_boost(diagonal_boost: float | None):
    """While tracing: dynamax's filters solve with ``psd_solve(..., diagonal_boost)``."""
    if diagonal_boost is None:
        yield
        return
    from dynamax.nonlinear_gaussian_ssm import inference_ekf, inference_ukf

    shipped = (inference_ekf.psd_solve, inference_ukf.psd_solve)
    boosted = functools.partial(shipped[0], diagonal_boost=diagonal_boost)
    inference_ekf.psd_solve = inference_ukf.psd_solve = boosted
    try:
        yield
    finally:
        inference_ekf.psd_solve, inference_ukf.psd_solve = shipped


_PEER_RUNNERS = {"filterpy": _filterpy, "dynamax": _dynamax}
_PEER_PACKAGES = {"filterpy": ("filterpy",), "dynamax": ("dynamax", "jax", "jaxlib")}


def _unavailable(peer: str) -> str | None:
    """Why ``peer`` cannot run here, or ``None``."""
    for package in _PEER_PACKAGES[peer]:
        try:
            metadata.version(package)
        except metadata.PackageNotFoundError:
            return f"package '{package}' is not installed (pip install '.[bench]')"
    return None


def relative_deviation(states: np.ndarray, reference: np.ndarray, scale: np.ndarray | None = None) -> float:
    """Largest |states - reference| over rows and components, each component relative to its
    largest magnitude in ``reference`` over the run, or to ``scale`` (one value per component,
    e.g. those magnitudes over a whole run of which ``states`` and ``reference`` are some rows)."""
    scale = np.max(np.abs(reference), axis=0) if scale is None else np.array(scale, dtype=float)
    scale[scale == 0] = 1.0
    return float(np.max(np.abs(states - reference) / scale))


def _machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            cpu = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")), cpu)
    except OSError:
        pass
    versions = {"python": platform.python_version(), "numpy": np.__version__, "fastarm": __version__}
    for package in ("filterpy", "dynamax", "jax", "jaxlib"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            pass
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "versions": versions}


def run(
    repeats: int = 5,
    steps: int = STEPS,
    peers: Sequence[str] = PEERS,
    filters: Sequence[str] = ALL_FILTERS,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Time fastarm and the peers on the paper problem and check that they agree.

    Parameters
    ----------
    repeats: timed whole runs per implementation (>= 5 for the published figures; the median
        is reported), after one warm-up run.
    steps: filter steps (714 for the paper scenario; fewer for a quick check).
    peers: some of :data:`PEERS`; one that is not installed is skipped with its reason.
    filters: some of :data:`ALL_FILTERS` (all by default); the peers run those of
        :data:`FILTERS`.
    log: called with one line per measurement (e.g. ``print``).

    Returns the content of the JSON file: ``results.<impl>.<filter>.us_per_step``,
    ``ratios.<peer>.<filter>`` (peer time / fastarm time), ``agreement.<peer>.<filter>``,
    ``skipped.<peer>`` and the problem, method and machine.
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise InputError(f"repeats = {repeats!r}: must be a positive integer")
    for peer in peers:
        if peer not in PEERS:
            raise InputError(f"unknown peer {peer!r}; choose from: {', '.join(PEERS)}")
    for name in filters:
        if name not in ALL_FILTERS:
            raise InputError(f"unknown filter {name!r}; choose from: {', '.join(ALL_FILTERS)}")
    say = log or (lambda line: None)
    problem = paper_problem(steps)
    results: dict = {"fastarm": {}}
    agreement: dict = {}
    ratios: dict = {}
    skipped: dict = {}
    reference: dict = {}
    for name in filters:
        timing = _time(_fastarm(problem, name), repeats, problem.steps)
        reference[name] = timing.states
        results["fastarm"][name] = timing.entry()
        say(f"fastarm  {name}: {timing.us_per_step:10.2f} us/step")
    for peer in peers:
        reason = _unavailable(peer)
        if reason is not None:
            skipped[peer] = reason
            say(f"{peer}: skipped, {reason}")
            continue
        results[peer], agreement[peer], ratios[peer] = {}, {}, {}
        for name in (n for n in filters if n in FILTERS):
            try:
                once = _PEER_RUNNERS[peer](problem, name)
                timing = _time(once, repeats, problem.steps)
            except Exception as error:  # a peer's own failure must not stop the others
                skipped[f"{peer}.{name}"] = f"{type(error).__name__}: {error}"
                say(f"{peer} {name}: skipped, {type(error).__name__}: {error}")
                continue
            deviation = relative_deviation(timing.states, reference[name])
            results[peer][name] = timing.entry()
            agreement[peer][name] = {
                "max_relative_deviation": deviation,
                "tolerance": TOLERANCES[name],
                "agrees": deviation <= TOLERANCES[name],
            }
            if peer == "dynamax":
                # dynamax adds 1e-9 I to every innovation covariance it solves with; without it:
                unboosted = np.asarray(_dynamax(problem, name, diagonal_boost=0.0)())
                agreement[peer][name]["max_relative_deviation_without_diagonal_boost"] = relative_deviation(
                    unboosted, reference[name]
                )
            ratios[peer][name] = timing.us_per_step / results["fastarm"][name]["us_per_step"]
            say(
                f"{peer:<8} {name}: {timing.us_per_step:10.2f} us/step, {ratios[peer][name]:8.1f}x fastarm's time, "
                f"deviation {deviation:.1e} (tolerance {TOLERANCES[name]:.0e})"
            )
    return {
        "problem": {
            "scenario": "fivebar paper",
            "seed": 1,
            "steps": problem.steps,
            "sample_period": float(problem.t[1] - problem.t[0]),
            "formulation": "paper",
            "states": 12,
            "settings": "paper (x0 3.6, P0 3.7, Q and R 3.8, alpha 0.001, beta 2, kappa 0)",
            "convention": "first row update only, then predict + update per row",
        },
        "method": {
            "per_step": "whole run / steps, in microseconds of wall time (us_per_step, the ratios) and of the "
            "process's CPU time over all its threads (cpu_us_per_step)",
            "statistic": "median",
            "repeats": repeats,
            "warm_up_runs": 1,
            "fastarm": "fastarm.estimate from Python (validation, conversion and output moments included)",
            "dynamax": "jax.jit, float64, compilation excluded",
            "ukf-additive": "fastarm's additive UKF (the paper's augmented UKF, fastarm's ukf, has no peer)",
            "fastarm_only": "fastarm's filters without a counterpart in the peers (ukf, iekf, sr-ukf, "
            "sr-ukf-additive) are timed the same way, fastarm alone",
            "agreement": "max over rows and states of |x_peer - x_fastarm| / max over rows |x_fastarm| per state",
            "dynamax_diagonal_boost": "dynamax's psd_solve adds 1e-9 I to the innovation covariance before every "
            "solve (fastarm and FilterPy do not); timed as shipped, and the deviation "
            "is also given with that boost set to 0",
        },
        "machine": _machine(),
        "results": results,
        "ratios": ratios,
        "agreement": agreement,
        "skipped": skipped,
    }


# Command line ---------------------------------------------------------------------------------


def add_command(commands) -> None:
    """Add ``fastarm bench`` to the ``commands`` subparsers of the ``fastarm`` parser."""
    parser = commands.add_parser(
        "bench",
        help="time fastarm's filters, the EKF and additive UKF against FilterPy and dynamax, on the paper problem",
        description="On the five-bar paper problem (714 steps of 14 ms, paper formulation and settings), time "
        "every fastarm filter called from Python, FilterPy's EKF and UKF and dynamax's EKF and UKF "
        "(jit, float64, compile excluded) in one run: whole run / steps, median of --repeats runs after a "
        "warm-up. Checks that the peers agree with fastarm (EKF 1e-8, UKF 1e-5 relative) and writes microseconds "
        "per step and the ratios peer / fastarm. FilterPy and dynamax come with pip install '.[bench]'; a peer "
        "that is missing is skipped and said so.",
    )
    parser.add_argument("--json", required=True, metavar="FILE", help="JSON file to write (atomically)")
    parser.add_argument(
        "--repeats", default="5", metavar="N", help="timed runs per implementation (default %(default)s)"
    )
    parser.add_argument(
        "--steps", default=str(STEPS), metavar="N", help=f"filter steps, at most {STEPS} (default %(default)s)"
    )
    parser.add_argument(
        "--peers",
        default=",".join(PEERS),
        metavar="P,P",
        help="comma-separated peers from filterpy, dynamax, or 'none' (default %(default)s)",
    )
    parser.add_argument(
        "--arm",
        action="store_true",
        help="instead: fastarm's EKF on the elastic Panda (28 states) against FilterPy's EKF driving the same "
        "model through Pinocchio (needs pin and filterpy, the bench extra; fastarm.bench_arm)",
    )
    parser.set_defaults(run=_run_command)


def _run_command(args) -> int:
    from .cli import integer_option
    from .io.atomic import atomic_output, check_folder

    check_folder(args.json)
    repeats = integer_option("repeats", args.repeats)
    if args.arm:
        from . import bench_arm

        for package in ("pin", "filterpy"):
            try:
                metadata.version(package)
            except metadata.PackageNotFoundError:
                raise InputError(f"fastarm bench --arm needs the package '{package}': pip install '.[bench]'") from None
        result = bench_arm.run(repeats=repeats)
        text = bench_arm.summary(result)
    else:
        peers = [] if args.peers.strip() == "none" else [p.strip() for p in args.peers.split(",") if p.strip()]
        result = run(
            repeats=repeats,
            steps=integer_option("steps", args.steps),
            peers=peers,
            log=lambda line: print(line, file=sys.stderr, flush=True),
        )
        text = _table(result)
    with atomic_output(args.json) as stream:
        json.dump(result, stream, indent=2)
        stream.write("\n")
    print(text)
    print(f"wrote {args.json}")
    return 0


def _table(result: dict) -> str:
    lines = [
        f"{'implementation':<16}{'filter':<14}{'us/step':>12}{'CPU us/step':>13}{'peer/fastarm':>14}{'deviation':>12}"
    ]
    for impl, per_filter in result["results"].items():
        for name, entry in per_filter.items():
            ratio = result["ratios"].get(impl, {}).get(name)
            deviation = result["agreement"].get(impl, {}).get(name, {}).get("max_relative_deviation")
            lines.append(
                f"{impl:<16}{name:<14}{entry['us_per_step']:>12.2f}{entry['cpu_us_per_step']:>13.2f}"
                f"{'' if ratio is None else f'{ratio:.1f}x':>14}{'' if deviation is None else f'{deviation:.1e}':>12}"
            )
    for peer, reason in result["skipped"].items():
        lines.append(f"{peer}: skipped ({reason})")
    return "\n".join(lines)
