"""Five-bar tracking control with estimated acceleration and jerk: the benchmark of every
controller with every state source on the default sine over 20 seeds, the robustness to ±10 %
errors on K, d and J over 100 draws, the open-loop derivative benchmark of the state sources
over encoder resolutions and rates, and one run of each headline pairing for the figures."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import fivebar_control
from ..fivebar_control import CONTROLLERS, STATE_SOURCES, FiveBarControlResult
from ..plots import plot_derivative_benchmark, plot_fivebar_control
from ..progress import progress
from . import write_metrics_and_report

__all__ = [
    "BENCHMARK_SEEDS",
    "QUICK_COUNTS",
    "ROBUSTNESS_DRAWS",
    "ROBUST_PAIRINGS",
    "Reproduction",
    "run",
    "write",
    "report_markdown",
]

BENCHMARK_SEEDS = 20
"""Sensor seeds of the benchmark (1 to 20)."""
ROBUSTNESS_DRAWS = 100
"""Parameter draws of the robustness study (seeds 1000 to 1099)."""
QUICK_COUNTS = (3, 10)
"""Benchmark seeds and robustness draws of a quick run (``fastarm reproduce --quick``)."""
PARAMETER_ERROR = 0.1
"""±10 % on K, d and J."""
ROBUST_PAIRINGS = (
    ("feedback-linearization", "ekf"),
    ("feedback-linearization-integral", "ekf"),
    ("feedback-linearization-disturbance", "ekf"),
    ("feedforward-pd", "ekf"),
    ("feedforward-pd", "true"),
)
"""The robustness study's pairings: each part of the robust variants, and the baseline."""
DERIVATIVE_TRAJECTORIES: dict[str, dict[str, Any]] = {
    "sine": {"trajectory": "sine", "duration": 10.0},
    "move": {"trajectory": "move", "duration": 3.0},
}
"""The derivative benchmark's recordings: the default sine (errors from 2 s) and the default move
(1 rad in 1 s, errors from 0, then 2 s at rest with the elastic mode ringing)."""
DERIVATIVE_BITS = (12, 14, 16, 18)
DERIVATIVE_RATES_HZ = (500, 1000, 2000)
DERIVATIVE_TABLE_RATE_HZ = 1000
"""The rate of the report's table; the figure has every rate."""
SINE_AMPLITUDES = (0.05, 0.2, 0.5)
SINE_FREQUENCIES_HZ = (0.1, 0.5, 1.0)
SINE_PAIRINGS = (
    ("feedback-linearization", "ekf"),
    ("feedback-linearization", "filtered-differences"),
    ("rigid-pd", "true"),
    ("feedforward-pd", "ekf"),
)
"""Other sines within the issue's ranges (amplitude up to 0.5 rad, frequency up to 1 Hz), one
seed: feedback linearisation with the EKF against its targets' two references and the
feed-forward PD."""
PAYS_BITS = (12, 14, 16, 18)
PAYS_BANDWIDTHS = (5.0, 10.0, 15.0, 30.0)
PAYS_PAIRINGS = (("feedback-linearization", "ekf"), ("feedforward-pd", "ekf"))
"""Where estimating jerk pays: feedback linearisation against the feed-forward PD, both on the
EKF, over the encoder resolution and the bandwidth λ (both controllers' gains follow λ), one
seed, the default sine."""
DERIVATIVE_FIGURE = "fivebar_control_derivatives"
FIGURES = (
    ("fivebar_control_fl_ekf", "feedback-linearization", "ekf"),
    ("fivebar_control_feedforward_pd_ekf", "feedforward-pd", "ekf"),
)


@dataclass(frozen=True)
class Reproduction:
    """The study results and the runs behind the figures."""

    seeds: int
    draws: int
    benchmark: list[dict[str, Any]]
    robustness: list[dict[str, Any]]
    derivatives: list[dict[str, Any]]
    sines: list[dict[str, Any]]
    pays: list[dict[str, Any]]
    runs: dict[str, FiveBarControlResult]


def run(quick: bool = False) -> Reproduction:
    """The benchmark (:data:`BENCHMARK_SEEDS` seeds), the robustness study
    (:data:`ROBUSTNESS_DRAWS` draws), both with :data:`QUICK_COUNTS` if ``quick``, and the
    figures' runs (default settings otherwise)."""
    seeds, draws = QUICK_COUNTS if quick else (BENCHMARK_SEEDS, ROBUSTNESS_DRAWS)
    pairings = [(c, s) for c in CONTROLLERS for s in STATE_SOURCES]
    benchmark = fivebar_control.study(pairings, seeds)
    robustness = fivebar_control.study(
        list(ROBUST_PAIRINGS), draws, parameter_error=PARAMETER_ERROR, parameter_seed=1000
    )
    runs = {name: fivebar_control.run(controller, states) for name, controller, states in FIGURES}
    sines = grid(
        [{"amplitude": a, "frequency": f} for a in SINE_AMPLITUDES for f in SINE_FREQUENCIES_HZ], SINE_PAIRINGS
    )
    pays = grid([{"encoder_bits": b, "bandwidth": w} for b in PAYS_BITS for w in PAYS_BANDWIDTHS], PAYS_PAIRINGS)
    return Reproduction(seeds, draws, benchmark, robustness, derivative_benchmark(), sines, pays, runs)


def grid(points: list[dict[str, Any]], pairings: tuple[tuple[str, str], ...]) -> list[dict[str, Any]]:
    """One run (seed 1) of each pairing at each point (settings for :func:`fastarm.fivebar_control.run`);
    each cell is the point with ``link_rmse_rad`` per ``controller/states`` (None if unstable)."""
    cells = []
    for point in progress(points, "five-bar grid"):
        results = fivebar_control.study(list(pairings), 1, **point)
        rmse = {f"{r['controller']}/{r['states']}": r["link_rmse_rad"].get("mean") for r in results}
        cells.append({**point, "link_rmse_rad": rmse})
    return cells


def derivative_benchmark() -> list[dict[str, Any]]:
    """Every source but ``true`` open loop on each recording of the grid, run one at a time so
    that the sources' µs per step are measured side by side. Each cell is a source's result of
    :func:`fastarm.fivebar_control.derivative_benchmark` with ``trajectory``, ``rate_hz`` and
    ``encoder_bits``."""
    grid = [
        (name, rate, bits)
        for name in DERIVATIVE_TRAJECTORIES
        for rate in DERIVATIVE_RATES_HZ
        for bits in DERIVATIVE_BITS
    ]
    cells = []
    for name, rate, bits in progress(grid, "derivative benchmark"):
        settings = {**DERIVATIVE_TRAJECTORIES[name], "dt": 1.0 / rate, "encoder_bits": bits}
        for result in fivebar_control.derivative_benchmark(**settings):
            cells.append({"trajectory": name, "rate_hz": rate, "encoder_bits": bits, **result})
    return cells


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def write(reproduction: Reproduction, output_dir: Path) -> dict[str, Any]:
    """Write the figures, ``metrics.json`` and ``report.md`` into ``output_dir``; returns the
    metrics. Keys: ``benchmark.<controller>.<states>.link_rmse_rad.{mean,p05,median,p95}``,
    ``.stable_fraction``, ``.us_per_step``; ``robustness.<controller>.<states>.stable_fraction``,
    ``.link_rmse_rad.median`` (over all draws, an unstable draw counting as infinite, so null when
    more than half are unstable) and ``.link_rmse_rad.stable`` (the spread over the stable draws);
    ``derivatives.<trajectory>.<rate_hz>.<encoder_bits>.<states>`` with ``velocity``,
    ``acceleration``, ``jerk`` (``rms_error``, ``relative_rms_error``, ``delay_s``),
    ``us_per_step``, ``failure`` and ``measured_after_s``; ``sines`` and ``pays``: lists of grid
    points (``amplitude``, ``frequency`` or ``encoder_bits``, ``bandwidth``) with ``link_rmse_rad``
    per ``controller/states`` (null if unstable)."""
    output_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"benchmark": {}, "robustness": {}, "settings": {}}
    for cell in reproduction.benchmark:
        entry = {
            "link_rmse_rad": cell["link_rmse_rad"],
            "stable_fraction": cell["stable_fraction"],
            "us_per_step": cell["us_per_step"],
        }
        result["benchmark"].setdefault(cell["controller"], {})[cell["states"]] = entry
    for cell in reproduction.robustness:
        entry = {
            "stable_fraction": cell["stable_fraction"],
            "link_rmse_rad": {"median": _finite(cell["link_rmse_median_all_rad"]), "stable": cell["link_rmse_rad"]},
        }
        result["robustness"].setdefault(cell["controller"], {})[cell["states"]] = entry
    result["settings"] = {
        "benchmark_seeds": reproduction.seeds,
        "robustness_draws": reproduction.draws,
        "parameter_error": PARAMETER_ERROR,
        "derivative_table_rate_hz": DERIVATIVE_TABLE_RATE_HZ,
        "defaults": dict(fivebar_control._DEFAULTS),
    }
    derivatives: dict[str, Any] = {}
    for cell in reproduction.derivatives:
        entry = {k: v for k, v in cell.items() if k not in ("trajectory", "rate_hz", "encoder_bits", "states")}
        by_rate = derivatives.setdefault(cell["trajectory"], {}).setdefault(str(cell["rate_hz"]), {})
        by_rate.setdefault(str(cell["encoder_bits"]), {})[cell["states"]] = entry
    result["derivatives"] = derivatives
    result["sines"] = reproduction.sines
    result["pays"] = reproduction.pays
    for name, run_result in reproduction.runs.items():
        plot_fivebar_control(run_result, output_dir / f"{name}.png")
    plot_derivative_benchmark(reproduction.derivatives, output_dir / f"{DERIVATIVE_FIGURE}.png")
    write_metrics_and_report(output_dir, result, report_markdown(result, prefix=""))
    return result


def _mrad(value: float | None) -> str:
    return "unstable" if value is None else f"{1e3 * value:.3f}"


def report_markdown(result: dict[str, Any], prefix: str) -> str:
    """The five-bar control section of a report; figure paths get ``prefix``."""
    benchmark = result["benchmark"]
    lines = [
        "# Five-bar tracking control with estimated acceleration and jerk",
        "",
        "The consistent five-bar (RK4 at 0.1 ms) tracks a sine of 0.5 rad at 0.5 Hz on both joints about "
        "the paper's x0. The controller runs at 1 kHz with zero-order hold and a 100 N·m limit. The sensors "
        "are 14-bit link encoders and a link velocity sensor of σ = 0.01 rad/s. λ = 15 rad/s. The plant "
        f"starts at rest. Link RMSE after 2 s of 10 s runs, mean over {result['settings']['benchmark_seeds']} "
        "sensor seeds [mrad] (fraction of stable runs where below 1):",
        "",
        "| controller | " + " | ".join(STATE_SOURCES) + " |",
        "|---" * (len(STATE_SOURCES) + 1) + "|",
    ]
    for controller in CONTROLLERS:
        cells = []
        for states in STATE_SOURCES:
            entry = benchmark[controller][states]
            mean = entry["link_rmse_rad"].get("mean")
            cell = _mrad(mean)
            if entry["stable_fraction"] < 1.0:
                cell += f" ({entry['stable_fraction']:.2f} stable)"
            cells.append(cell)
        lines.append(f"| {controller} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Robustness: the controller's and the estimator's K, d and J off by up to "
        f"±{100 * result['settings']['parameter_error']:.0f} % ({result['settings']['robustness_draws']} seeded draws; "
        "the median counts an unstable draw as infinite):",
        "",
        "| controller | states | stable fraction | median link RMSE [mrad] |",
        "|---|---|---|---|",
    ]
    for controller, by_states in result["robustness"].items():
        for states, entry in by_states.items():
            median = _mrad(entry["link_rmse_rad"]["median"])
            lines.append(f"| {controller} | {states} | {entry['stable_fraction']:.2f} | {median} |")
    lines += ["", *sines_table(result), "", *pays_table(result), ""]
    lines += ["", *derivative_table(result), ""]
    lines += [f"![open-loop derivative benchmark]({prefix}{DERIVATIVE_FIGURE}.png)", ""]
    for name, controller, states in FIGURES:
        lines += [f"{controller} with {states}:", "", f"![{controller} with {states}]({prefix}{name}.png)", ""]
    return "\n".join(lines)


def _relative(entry: dict[str, Any] | None) -> str:
    if entry is None:
        return "failed"
    delay = entry["delay_s"]
    lag = "" if delay is None else f" ({1e3 * delay:+.0f} ms)"
    return f"{100 * entry['relative_rms_error']:.3g} %{lag}"


def derivative_table(result: dict[str, Any]) -> list[str]:
    """The derivative benchmark at the table's rate, as markdown lines."""
    rate = str(result["settings"]["derivative_table_rate_hz"])
    lines = [
        f"Open-loop derivative benchmark at {int(rate) / 1000:g} kHz: every source on the same recording (feedback "
        "linearisation on the true state), RMS error over the true quantity's RMS, in brackets the delay of the "
        "cross-correlation peak (none where the error exceeds the signal):",
        "",
        "| trajectory | encoder bits | states | velocity | acceleration | jerk | µs/step |",
        "|---|---|---|---|---|---|---|",
    ]
    for trajectory, by_rate in result["derivatives"].items():
        for bits, by_source in by_rate[rate].items():
            for states, entry in by_source.items():
                cells = [_relative(entry.get(q)) for q in ("velocity", "acceleration", "jerk")]
                lines.append(
                    f"| {trajectory} | {bits} | {states} | " + " | ".join(cells) + f" | {entry['us_per_step']:.2f} |"
                )
    return lines


def _ratio(numerator: float | None, denominator: float | None) -> str:
    if numerator is None:
        return "unstable"
    if denominator is None:
        return "reference unstable"
    return f"{numerator / denominator:.3g}"


def sines_table(result: dict[str, Any]) -> list[str]:
    """Feedback linearisation with the EKF on other sines, against its targets, as markdown lines."""
    lines = [
        "Other sines (one seed): link RMSE after 2 s [mrad] of feedback linearisation with the EKF (target ≤ 0.5), "
        "its ratio to the same controller on the filtered differences (target ≤ 0.1) and to the rigid PD on the "
        "true state (target ≤ 0.01), and the feed-forward PD with the EKF:",
        "",
        "| amplitude [rad] | frequency [Hz] | FL + EKF | ratio to FL + filtered differences | ratio to rigid PD "
        "| feed-forward PD + EKF |",
        "|---|---|---|---|---|---|",
    ]
    for cell in result["sines"]:
        rmse = cell["link_rmse_rad"]
        fl = rmse["feedback-linearization/ekf"]
        lines.append(
            f"| {cell['amplitude']:g} | {cell['frequency']:g} | {_mrad(fl)} "
            f"| {_ratio(fl, rmse['feedback-linearization/filtered-differences'])} "
            f"| {_ratio(fl, rmse['rigid-pd/true'])} | {_mrad(rmse['feedforward-pd/ekf'])} |"
        )
    return lines


def pays_table(result: dict[str, Any]) -> list[str]:
    """Feedback linearisation against the feed-forward PD over resolution and bandwidth."""
    bandwidths = sorted({cell["bandwidth"] for cell in result["pays"]})
    lines = [
        "Where estimating jerk pays: link RMSE of feedback linearisation over that of the feed-forward PD, both "
        "on the EKF, default sine, one seed (below 1: jerk pays):",
        "",
        "| encoder bits | " + " | ".join(f"λ = {w:g} rad/s" for w in bandwidths) + " |",
        "|---" * (len(bandwidths) + 1) + "|",
    ]
    for bits in sorted({cell["encoder_bits"] for cell in result["pays"]}):
        ratios = []
        for w in bandwidths:
            (cell,) = [c for c in result["pays"] if (c["encoder_bits"], c["bandwidth"]) == (bits, w)]
            rmse = cell["link_rmse_rad"]
            ratios.append(_ratio(rmse["feedback-linearization/ekf"], rmse["feedforward-pd/ekf"]))
        lines.append(f"| {bits} | " + " | ".join(ratios) + " |")
    return lines
