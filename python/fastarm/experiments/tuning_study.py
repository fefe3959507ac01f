"""Noise covariances learned from a log, on robots the filter does not know: per seeded draw, a
five-bar whose parameters differ from the nominal ones by ±10 %, driven by the paper's torques
plus an unmodelled torque disturbance, measured by sensors better than the paper's. The EKF in
the consistent formulation with the paper's Q and R, the same filter with Q and R learned from
the log alone (``fastarm tune``, physical structure), and the smoother with the learned ones:
acceleration and jerk RMSE after 1 s, and the ratios to the first.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import fivebar
from ..estimation import estimate
from ..plots import plot_tuning_study
from ..progress import progress
from ..tuning import tune
from . import write_metrics_and_report

__all__ = ["DRAWS", "QUICK_DRAWS", "TARGETS", "Reproduction", "draw", "report_markdown", "run", "write"]

DRAWS = 5
"""Seeded draws of robot, disturbance and sensor noise (seeds 1 to 5)."""
QUICK_DRAWS = 1
"""Draws of a quick run (``fastarm reproduce --quick``)."""
PARAMETERS = ("K1", "K2", "J1", "J2", "B1", "B2", "I1", "I4")
"""The parameters drawn ±10 % off their nominal values (a random sign each)."""
PARAMETER_ERROR = 0.1
DISTURBANCE_N_M = (0.3, 0.4)
"""Amplitude of the unmodelled torque on each motor: two sines each, of random phase, at 0.5 to
2 Hz."""
SENSOR_STD = (np.deg2rad(1.0), 0.5)
"""Standard deviation of the angle (rad) and velocity (rad/s) sensors: the paper's R has 5° and
2 rad/s."""
FILTER = "ekf"
FORMULATION = "consistent"
RMSE_AFTER = 1.0
DERIVED = ("ddq_l1", "ddq_l2", "dddq_l1", "dddq_l2")
TARGETS = {"learned": 0.7, "learned-smoothed": 0.5}
"""The largest RMSE ratio to the paper's Q and R accepted for each derived quantity."""


@dataclass(frozen=True)
class Draw:
    """One draw: the simulated log (its truth and measurements) and the nominal input the
    filters are told."""

    seed: int
    overrides: dict[str, float]
    simulation: fivebar.FiveBarSimulation
    nominal_input: np.ndarray


def draw(seed: int) -> Draw:
    """The robot, disturbance and sensor noise of ``seed`` (10 s at the paper's 14 ms)."""
    rng = np.random.default_rng(seed)
    nominal = fivebar.parameters(None)
    overrides = {name: nominal[name] * (1 + PARAMETER_ERROR * rng.choice([-1.0, 1.0])) for name in PARAMETERS}
    dt = fivebar.PAPER["sample_period"]
    t = np.arange(int(round(fivebar.PAPER["duration"] / dt)) + 1) * dt
    u = np.tile(fivebar.PAPER["input"], (t.size, 1))
    frequencies = rng.uniform(0.5, 2.0, size=(2, 2))
    phases = rng.uniform(0, 2 * np.pi, size=(2, 2))
    disturbance = np.column_stack(
        [
            a * np.sin(2 * np.pi * frequencies[j] * t[:, None] + phases[j]).sum(axis=1) / 2
            for j, a in enumerate(DISTURBANCE_N_M)
        ]
    )
    angle, velocity = SENSOR_STD
    covariance = np.diag([angle**2, angle**2, velocity**2, velocity**2])
    simulation = fivebar.simulate(u=u + disturbance, params=overrides, measurement_covariance=covariance, seed=seed)
    return Draw(seed, overrides, simulation, u)


@dataclass(frozen=True)
class Reproduction:
    """Per draw, the RMSE of each variant and the tuning's record; the first draw's runs for the
    figure."""

    draws: list[dict[str, Any]]
    example: dict[str, Any]


def run(quick: bool = False) -> Reproduction:
    """Every draw (:data:`DRAWS`, or :data:`QUICK_DRAWS` if ``quick``)."""
    records: list[dict[str, Any]] = []
    example: dict[str, Any] = {}
    for seed in progress(range(1, 1 + (QUICK_DRAWS if quick else DRAWS)), "noise learning, per draw"):
        d = draw(seed)
        sim = d.simulation
        log: dict[str, Any] = {"t": sim.t, "z": sim.measurements, "u": d.nominal_input}
        paper = estimate("fivebar", FILTER, FORMULATION, **log)
        learned = tune("fivebar", FILTER, FORMULATION, structure="physical", **log)
        noise: dict[str, Any] = {"Q": learned.Q, "R": learned.R}
        forward = estimate("fivebar", FILTER, FORMULATION, **log, **noise)
        smoothed = estimate("fivebar", FILTER, FORMULATION, **log, **noise, smooth=True)
        runs = {"paper": paper, "learned": forward, "learned-smoothed": smoothed}
        rmse = {name: _rmse(sim, r) for name, r in runs.items()}
        records.append(
            {
                "seed": seed,
                "overrides": d.overrides,
                "rmse": rmse,
                "ratio": {
                    name: {q: rmse[name][q] / rmse["paper"][q] for q in DERIVED}
                    for name in ("learned", "learned-smoothed")
                },
                "variances": learned.variances,
                "before": learned.before,
                "after": learned.after,
                "evaluations": int(learned.convergence.size),
                "converged": learned.converged,
            }
        )
        if not example:
            example = {"simulation": sim, "runs": runs, "tuning": learned}
    return Reproduction(records, example)


def _rmse(simulation: fivebar.FiveBarSimulation, result) -> dict[str, float]:
    after = simulation.t > RMSE_AFTER
    return {q: float(np.sqrt(np.mean((result.estimate(q)[after] - simulation.true(q)[after]) ** 2))) for q in DERIVED}


def write(reproduction: Reproduction, output_dir: Path) -> dict[str, Any]:
    """Write the figures, ``metrics.json`` and ``report.md``; returns the metrics. Keys:
    ``draws[i]`` (``seed``, ``overrides``, ``rmse.<variant>.<quantity>``,
    ``ratio.<variant>.<quantity>``, the learned ``variances``, the fit ``before`` and ``after``),
    ``worst_ratio.<variant>`` (the largest ratio over draws and quantities) and ``settings``."""
    output_dir.mkdir(parents=True, exist_ok=True)
    worst = {
        name: max(max(r["ratio"][name].values()) for r in reproduction.draws)
        for name in ("learned", "learned-smoothed")
    }
    result = {
        "settings": {
            "draws": len(reproduction.draws),
            "filter": FILTER,
            "formulation": FORMULATION,
            "parameters": list(PARAMETERS),
            "parameter_error": PARAMETER_ERROR,
            "disturbance_n_m": list(DISTURBANCE_N_M),
            "sensor_std": list(SENSOR_STD),
            "rmse_after_s": RMSE_AFTER,
            "targets": TARGETS,
        },
        "draws": reproduction.draws,
        "worst_ratio": worst,
    }
    example = reproduction.example
    plot_tuning_study(example["simulation"], example["runs"], example["tuning"], output_dir / "tuning.png")
    write_metrics_and_report(output_dir, result, report_markdown(result, prefix=""))
    return result


def report_markdown(result: dict[str, Any], prefix: str) -> str:
    """The noise-learning section of a report; figure paths get ``prefix``."""
    s = result["settings"]
    lines = [
        "# Noise covariances learned from the log",
        "",
        f"{s['draws']} seeded draws of a five-bar whose {', '.join(s['parameters'])} are each ±10 % off (the filter "
        f"keeps the nominal values), an unmodelled torque of up to {s['disturbance_n_m'][0]} and "
        f"{s['disturbance_n_m'][1]} N m on the motors, and sensors of {np.rad2deg(s['sensor_std'][0]):.1f}° and "
        f"{s['sensor_std'][1]} rad/s. The {s['filter'].upper()} ({s['formulation']}) with the paper's Q and R, with Q "
        "and R learned from the log alone (physical structure), and the smoother with the learned ones. RMSE after "
        f"{s['rmse_after_s']:.0f} s as a ratio to the paper's Q and R (targets: "
        + ", ".join(f"{name} ≤ {value}" for name, value in s["targets"].items())
        + "):",
        "",
        "| seed | variant | " + " | ".join(DERIVED) + " |",
        "|---" * (2 + len(DERIVED)) + "|",
    ]
    for record in result["draws"]:
        for name, ratios in record["ratio"].items():
            lines.append(f"| {record['seed']} | {name} | " + " | ".join(f"{ratios[q]:.2f}" for q in DERIVED) + " |")
    lines += [
        "",
        "Largest ratio over the draws: " + ", ".join(f"{k} {v:.2f}" for k, v in result["worst_ratio"].items()) + ".",
        "",
        f"![noise learning, seed 1]({prefix}tuning.png)",
        "",
    ]
    return "\n".join(lines)
