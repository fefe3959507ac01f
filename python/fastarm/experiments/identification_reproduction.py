"""Identification of the five-bar from closed-loop logs: the accuracy and the coverage of the
95 % intervals of every method and both sensor sets (two-encoder, link-only) over 100 seeded logs
of the motor PD tracking the excitation, on the paper's robot and on one whose joint parameters
all differ; one identification of each, validated on a second log, for the figures."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import fivebar, fivebar_control, identification
from ..plots import plot_fivebar_excitation, plot_identification
from ..progress import progress
from . import write_metrics_and_report

__all__ = ["LOGS", "QUICK_LOGS", "ROBOTS", "Reproduction", "report_markdown", "run", "write"]

LOGS = 100
"""Seeded logs per robot (sensor seeds 1 to 100)."""
QUICK_LOGS = 10
"""Logs per robot of a quick run (``fastarm reproduce --quick``)."""
ROBOTS: dict[str, dict[str, float]] = {
    "paper": {},
    "other": {"K1": 130.0, "K2": 170.0, "J1": 0.8, "J2": 1.8, "B1": 0.2, "B2": 0.12, "I1": 1.3, "I4": 2.4},
}
"""The paper's robot (Tables 1 and 2) and one whose every joint parameter differs."""
PAR2_ROBOTS: dict[str, dict[str, float]] = {
    "calibrated": {},
    "heavier platform, other friction": {"M_p": 0.05, "f_v": 0.08, "f_d": 0.4},
}
"""PAR2 plants identified from 3 cycles: the default (calibrated) plant and another."""
PAR2_CONTROLLERS = ("pd", "dm")
TARGETS_PCT = {
    "two-encoder": {"d": 0.5, "c": 5.0, "K": 0.5, "J": 0.5, "B": 3.0},
    "link-only": {"d": 5.0, "K": 5.0, "J": 5.0},
}
"""The largest error accepted on every log, in % of the truth, per sensor set."""


@dataclass(frozen=True)
class Reproduction:
    """Per robot: the study's records and one identification with its validation."""

    logs: int
    studies: dict[str, dict[str, list[dict[str, Any]]]]
    examples: dict[str, identification.Identification]
    validations: dict[str, dict[str, Any]]
    predictions: dict[str, dict[str, Any]]
    par2: dict[str, Any]


def run(quick: bool = False) -> Reproduction:
    """Run the study on every robot of :data:`ROBOTS` (:data:`LOGS` logs each, or
    :data:`QUICK_LOGS` if ``quick``) and one example identification each."""
    count = QUICK_LOGS if quick else LOGS
    studies, examples, validations, predictions = {}, {}, {}, {}
    for name in progress(ROBOTS, "identification, per robot"):
        params = fivebar.parameters(ROBOTS[name])
        # The link-only form's method only chooses the start of its nonlinear least squares: one.
        methods = {"two-encoder": identification.METHODS, "link-only": (identification.DEFAULT_METHOD,)}
        studies[name] = {
            sensors: identification.study(count, methods[sensors], params=params, sensors=sensors)
            for sensors in identification.SENSOR_SETS
        }
        excitation = fivebar_control.excitation(params=params)
        settings = {"trajectory": (excitation.t, excitation.q_d), **identification.LOG_SETTINGS}
        logs = []
        for seed in (1, 2):
            result = fivebar_control.run("motor-pd", "true", params=params, seed=seed, **settings)
            z = result.measurement
            logs.append((result.t, z[:, 0:2], z[:, 2:4], result.torque))
        example = identification.identify("fivebar", logs[0], params=params)
        examples[name] = example
        fitted = example.model_params(params)
        identified = identification.predict_torque(logs[1], fitted)
        default = identification.predict_torque(logs[1], None)
        validations[name] = {
            "identified": list(identified["normalised_rms_error"]),
            "default": list(default["normalised_rms_error"]),
        }
        predictions[name] = identification.predict_torque(logs[0], fitted)
    return Reproduction(count, studies, examples, validations, predictions, par2_study())


def par2_study() -> dict[str, Any]:
    """PAR2's combinations identified (WLS) from 3 cycles of each controller on each plant of
    :data:`PAR2_ROBOTS`, against the plant's."""
    from .. import control, par2

    result: dict[str, Any] = {"robots": {}}
    for name, overrides in PAR2_ROBOTS.items():
        params = par2.parameters(overrides)
        truth = identification.par2_combinations(params)
        entry: dict[str, Any] = {"truth": truth, "overrides": overrides}
        for controller in PAR2_CONTROLLERS:
            run = control.closed_loop(controller, cycles=3, params=params)
            found = identification.identify("par2", (run["t"], run["q_measured"], run["tau"]), params=params)
            entry[controller] = {
                p: {**found.parameters[p], "error_pct": 100 * (found.parameters[p]["value"] / truth[p] - 1)}
                for p in identification.PAR2_COMBINATIONS
            }
        result["robots"][name] = entry
    return result


def write(reproduction: Reproduction, output_dir: Path) -> dict[str, Any]:
    """Write the figures, ``metrics.json`` and ``report.md`` into ``output_dir``; returns the
    metrics. Keys: ``coverage.<robot>.<sensors>.<method>.joint<i>.<parameter>`` with
    ``coverage``, ``max_error_pct``, ``rms_error_pct``, ``mean_rel_std_pct``;
    ``whiteness_p_median.<robot>.<sensors>.<method>``; ``cutoff_hz.<robot>.<sensors>``;
    ``example.<robot>`` (the identification of log 1, as
    ``fastarm identify --json`` writes it), ``validation.<robot>`` (normalised RMS torque
    error on log 2 with the identified and with the paper's parameters, per joint);
    ``par2.robots.<robot>.<controller>.<combination>`` (``value``, ``std``, ``rel_std_pct``,
    ``error_pct``) with ``par2.robots.<robot>.truth``."""
    output_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {
        "settings": {
            "logs": reproduction.logs,
            "robots": ROBOTS,
            "targets_pct": TARGETS_PCT,
            "log": identification.LOG_SETTINGS,
            "default_method": identification.DEFAULT_METHOD,
        },
        "coverage": {},
        "whiteness_p_median": {},
        "cutoff_hz": {},
        "example": {},
        "validation": reproduction.validations,
        "par2": reproduction.par2,
    }
    for robot, by_sensors in reproduction.studies.items():
        for key in ("coverage", "whiteness_p_median", "cutoff_hz"):
            result[key][robot] = {}
        for sensors, records in by_sensors.items():
            result["coverage"][robot][sensors] = {
                r["method"]: {f"joint{i + 1}": joint for i, joint in enumerate(r["joints"])} for r in records
            }
            result["whiteness_p_median"][robot][sensors] = {r["method"]: r["whiteness_p_median"] for r in records}
            result["cutoff_hz"][robot][sensors] = records[0]["cutoff_hz"]
    for robot, example in reproduction.examples.items():
        result["example"][robot] = example.json()
        reference = identification.reference_values("fivebar", ROBOTS[robot])
        plot_identification(example, reproduction.predictions[robot], reference, output_dir / f"{robot}.png")
    plot_fivebar_excitation(fivebar_control.excitation(), output_dir / "excitation.png")
    write_metrics_and_report(output_dir, result, report_markdown(result, prefix=""))
    return result


def report_markdown(result: dict[str, Any], prefix: str) -> str:
    """The identification section of a report; figure paths get ``prefix``."""
    logs = result["settings"]["logs"]
    lines = [
        "# Identification of the five-bar from closed-loop logs",
        "",
        f"{logs} seeded logs per robot: the motor PD tracking the excitation for 20 s at 1 kHz, 16-bit link and "
        "motor encoders, 1 % torque noise on the plant. Per method, the coverage of the 95 % intervals and the "
        "largest error over the logs [%]:",
        "",
        "| robot | sensors | method | joint | " + " | ".join(identification.PARAMETERS) + " |",
        "|---" * (4 + len(identification.PARAMETERS)) + "|",
    ]
    for robot, by_sensors in result["coverage"].items():
        for sensors, methods in by_sensors.items():
            for method, joints in methods.items():
                for joint, entries in joints.items():
                    cells = [
                        f"{100 * entries[p]['coverage']:.0f} % / {entries[p]['max_error_pct']:.3g}"
                        for p in identification.PARAMETERS
                    ]
                    lines.append(f"| {robot} | {sensors} | {method} | {joint} | " + " | ".join(cells) + " |")
    lines += ["", "PAR2, from 3 cycles of each controller, error of each combination [%]:", ""]
    lines += ["| plant | controller | " + " | ".join(identification.PAR2_COMBINATIONS) + " |"]
    lines += ["|---" * (2 + len(identification.PAR2_COMBINATIONS)) + "|"]
    for robot, entry in result["par2"]["robots"].items():
        for controller in PAR2_CONTROLLERS:
            cells = [f"{entry[controller][p]['error_pct']:+.3f}" for p in identification.PAR2_COMBINATIONS]
            lines.append(f"| {robot} | {controller} | " + " | ".join(cells) + " |")
    lines += ["", f"![excitation]({prefix}excitation.png)", ""]
    for robot in result["example"]:
        lines += [f"{robot} robot, log 1:", "", f"![identification, {robot}]({prefix}{robot}.png)", ""]
    return "\n".join(lines)
