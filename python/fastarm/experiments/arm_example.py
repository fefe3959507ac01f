"""An arm from its URDF, end to end: the three-joint elastic arm the project ships
(``examples/robots/arm3.urdf`` with ``arm3_elasticity.toml``) tracks the default sine under its
built-in controller at 1 kHz with 16-bit link and motor encoders; the EKF with the default
settings (``docs/rigid_body.md``, default settings) estimates link acceleration and jerk, which
no sensor measures. Reported: the RMSE after 1 s of each joint as a fraction of the quantity's
RMS, against the targets of 5 % (acceleration) and 15 % (jerk).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import robot
from ..estimation import EstimationResult, estimate
from ..plots import plot_arm_simulation
from . import write_metrics_and_report

__all__ = ["ROBOT_FOLDER", "TARGETS", "Example", "report_markdown", "run", "write"]

ROBOT_FOLDER = Path(__file__).resolve().parents[3] / "examples" / "robots"
"""Where the shipped URDF and elasticity table are."""
FILTER = "ekf"
DURATION = 10.0
RMSE_AFTER = 1.0
TARGETS = {"ddq": 0.05, "dddq": 0.15}
"""The largest RMSE accepted, as a fraction of the true quantity's RMS."""


@dataclass(frozen=True)
class Example:
    """The simulated log and the estimate."""

    simulation: robot.ArmSimulation
    estimate: EstimationResult


def load() -> robot.Robot:
    """The shipped three-joint elastic arm."""
    return robot.load(ROBOT_FOLDER / "arm3.urdf", elasticity=ROBOT_FOLDER / "arm3_elasticity.toml")


def run(seed: int = 1) -> Example:
    """Simulate and estimate (about 10,000 filter steps)."""
    arm = load()
    simulation = robot.simulate(arm, duration=DURATION, seed=seed)
    result = estimate(
        arm, FILTER, t=simulation.t, z=simulation.measurements, u=simulation.inputs, init="first-measurement"
    )
    return Example(simulation, result)


def relative_errors(example: Example) -> dict[str, dict[str, float]]:
    """``{quantity: {joint: RMSE / RMS}}`` after :data:`RMSE_AFTER` s."""
    late = example.simulation.t > RMSE_AFTER
    errors: dict[str, dict[str, float]] = {}
    for quantity in TARGETS:
        errors[quantity] = {}
        for joint in example.simulation.robot.joint_names:
            truth = example.simulation.column(f"true_{quantity}_{joint}")[late]
            error = example.estimate.estimate(f"{quantity}_{joint}")[late] - truth
            errors[quantity][joint] = float(np.sqrt(np.mean(error**2) / np.mean(truth**2)))
    return errors


def write(example: Example, output_dir: Path) -> dict[str, Any]:
    """Write the figure, ``metrics.json`` and ``report.md``; returns the metrics: ``errors``
    (``quantity.joint``: RMSE over RMS), ``targets``, ``met``, ``diagnostics`` and ``settings``."""
    output_dir.mkdir(parents=True, exist_ok=True)
    plot_arm_simulation(example.simulation, output_dir / "arm3.png", example.estimate)
    errors = relative_errors(example)
    arm = example.simulation.robot
    result = {
        "settings": {
            "robot": arm.name,
            "kind": arm.kind,
            "joints": arm.joint_names,
            "filter": FILTER,
            "duration_s": DURATION,
            "rows": int(example.simulation.t.size),
            "rmse_after_s": RMSE_AFTER,
        },
        "errors": errors,
        "targets": TARGETS,
        "met": all(value <= TARGETS[q] for q, joints in errors.items() for value in joints.values()),
        "diagnostics": {k: v for k, v in example.estimate.diagnostics.items() if isinstance(v, int | float)},
    }
    write_metrics_and_report(output_dir, result, report_markdown(result, prefix=""))
    return result


def report_markdown(result: dict[str, Any], prefix: str) -> str:
    """The arm section of a report; figure paths get ``prefix``."""
    s = result["settings"]
    names = {"ddq": "acceleration", "dddq": "jerk"}
    lines = [
        "# An arm from its URDF",
        "",
        f"The {s['kind']} arm `{s['robot']}` ({len(s['joints'])} joints, `examples/robots`) tracks the default sine "
        f"for {s['duration_s']:.0f} s at 1 kHz, measured by 16-bit link and motor encoders; the "
        f"{s['filter'].upper()} with the default settings estimates what no sensor measures. RMSE after "
        f"{s['rmse_after_s']:.0f} s as a percentage of the true quantity's RMS:",
        "",
        "| quantity | " + " | ".join(s["joints"]) + " | target |",
        "|---" * (len(s["joints"]) + 2) + "|",
    ]
    for quantity, joints in result["errors"].items():
        cells = " | ".join(f"{100 * joints[j]:.1f} %" for j in s["joints"])
        lines.append(f"| {names[quantity]} | {cells} | ≤ {100 * result['targets'][quantity]:.0f} % |")
    lines += ["", f"![{s['robot']}: truth and estimates]({prefix}arm3.png)", ""]
    return "\n".join(lines)
