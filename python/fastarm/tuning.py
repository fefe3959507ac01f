"""Noise covariances learned from a log: the Q and R under which a filter's innovations are most
likely, with no truth used.

The search is the Rust core's (``crates/fastarm-core/src/estimate/tuning.rs``): maximum
likelihood by the prediction-error decomposition (Schweppe 1965; Ljung 1999, section 7.4),

    ln L(θ) = −½ Σ_k (ν_kᵀ S_k⁻¹ ν_k + ln det S_k + m_k ln 2π),

over the variances ``e^θ`` of the chosen structure, by Nelder–Mead with restarts; standard errors
from the inverse Hessian. See docs/estimation.md, "Noise covariances from data".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core
from .estimation import STUCK_AFTER, STUCK_THRESHOLD, _resolve, check_rows, target
from .robot import Robot

__all__ = ["STRUCTURES", "TuningResult", "tune"]

STRUCTURES = tuple(_core.noise_structures())
"""``physical`` (default: one variance per unmodelled torque the model declares, on each link and
each motor of the five-bar, plus one per measurement component) or ``diagonal`` (one per state
and per measurement component)."""


@dataclass(frozen=True)
class TuningResult:
    """Learned noise covariances.

    Attributes
    ----------
    Q, R: the learned process and measurement noise covariances; Q is the noise over
        ``settings["Q_period"]`` seconds, as :func:`fastarm.estimate` takes it.
    variances: per parameter, process terms first: ``name``, ``unit`` (of its standard
        deviation), ``description``, ``kind`` (``process`` or ``measurement``), ``initial`` and
        ``value`` (variances), ``log_std`` (standard error of ``ln value``, about its relative
        standard error; None where the log does not determine it), ``at_bound`` (the search
        stopped at the edge of its range).
    before, after: ``log_likelihood``, ``mean_nis``, ``mean_components`` (the mean NIS of a
        consistent filter), ``rows`` with the starting and with the learned Q and R.
    convergence: the best ``−ln L`` after each likelihood evaluation of the search.
    restarts, converged, hessian_positive_definite: how the search ended.
    settings: the filter's settings (filter, formulation, structure, ...).
    """

    Q: np.ndarray
    R: np.ndarray
    variances: list[dict[str, Any]]
    before: dict[str, float]
    after: dict[str, float]
    convergence: np.ndarray
    restarts: int
    converged: bool
    hessian_positive_definite: bool
    settings: dict = field(repr=False)


def tune(
    model: str | Robot = "fivebar",
    filter: str = "ukf",
    formulation: str | None = None,
    *,
    t,
    z,
    u=None,
    structure: str = "physical",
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
    params=None,
    max_evaluations: int = 20_000,
    tolerance: float = 1e-4,
) -> TuningResult:
    """Learn Q and R from a log for ``filter`` on ``formulation``.

    Parameters
    ----------
    model, filter, formulation, t, z, u, x0, init, P0, Q_period, alpha, beta, kappa, repair, gate, stuck_after,
    params:
        as for :func:`fastarm.estimate`: the filter whose Q and R are learned, as it will run.
    structure: one of :data:`STRUCTURES`.
    Q, R: where the search starts (default the paper's (3.8)); a structure's parameter starts at
        the value that reproduces the diagonal entry it acts on most.
    max_evaluations: the largest number of likelihood evaluations of the search (each is one
        forward pass over the log); the Hessian's come on top.
    tolerance: the search ends when its simplex's ``−ln L`` values spread less than this.
    """
    if structure not in STRUCTURES:
        from .errors import InputError

        raise InputError(f"unknown structure {structure!r}; choose one of: {', '.join(STRUCTURES)}")
    goal = target(model, formulation)
    settings, arrays = _resolve(goal, filter, x0, init, P0, Q, R, Q_period, alpha, beta, kappa, repair, gate, params)
    out = _core.tune(
        filter,
        goal.formulation,
        *check_rows(goal, t, z, u),
        **arrays,
        stuck=None if stuck_after is None else (float(stuck_after), STUCK_THRESHOLD),
        structure=structure,
        max_evaluations=int(max_evaluations),
        tolerance=float(tolerance),
    )
    settings["structure"] = structure
    settings["Q_period"] = out["Q_period"]
    return TuningResult(
        Q=out["Q"],
        R=out["R"],
        variances=out["variances"],
        before=out["before"],
        after=out["after"],
        convergence=out["convergence"],
        restarts=out["restarts"],
        converged=out["converged"],
        hessian_positive_definite=out["hessian_positive_definite"],
        settings=settings,
    )
