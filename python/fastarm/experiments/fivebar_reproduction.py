"""Reproduction of the five-bar paper: EKF and UKF estimates of link acceleration and jerk
(paper Figs. 4-11), in the paper's 12-state formulation and in the consistent one."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import fivebar
from ..estimation import FILTERS, EstimationResult, estimate
from ..estimation import PAPER_MEASURED as FORMULATIONS
from ..plots import plot_estimates
from ..progress import progress
from . import write_metrics_and_report

__all__ = ["FIGURES", "RMSE_AFTER", "FiveBarReproduction", "run", "write"]

RMSE_AFTER = 1.0
"""RMSE is taken over t > 1 s, after the initial transient."""

DERIVED = ("ddq_l1", "ddq_l2", "dddq_l1", "dddq_l2")
"""The quantities the formulations differ in: link acceleration and jerk."""

SEEDS = 30
"""Noise seeds of the seed study: one seed is one draw, the ratio's spread needs several."""
QUICK_SEEDS = 5
"""Noise seeds of a quick run (``fastarm reproduce --quick``)."""

FIGURES = (
    ("fig04_q_l1", "q_l1", "Fig. 4: link position q_l1"),
    ("fig05_q_m1", "q_m1", "Fig. 5: motor position q_m1"),
    ("fig06_dq_l1", "dq_l1", "Fig. 6: link velocity dq_l1/dt"),
    ("fig07_dq_m1", "dq_m1", "Fig. 7: motor velocity dq_m1/dt"),
    ("fig08_ddq_l1", "ddq_l1", "Fig. 8: link acceleration d²q_l1/dt²"),
    ("fig09_ddq_l2", "ddq_l2", "Fig. 9: link acceleration d²q_l2/dt²"),
    ("fig10_dddq_l1", "dddq_l1", "Fig. 10: link jerk d³q_l1/dt³"),
    ("fig11_dddq_l2", "dddq_l2", "Fig. 11: link jerk d³q_l2/dt³"),
)


@dataclass(frozen=True)
class FiveBarReproduction:
    """The simulated run and every filter's estimate on it, keyed ``(filter, formulation)``."""

    simulation: fivebar.FiveBarSimulation
    runs: dict[tuple[str, str], EstimationResult]
    seed_ratios: dict[str, np.ndarray]
    """Per filter, (seeds, 4) ratios paper / consistent RMSE of :data:`DERIVED`."""

    def rmse(self) -> dict:
        """``rmse[filter][formulation][quantity]`` over t > :data:`RMSE_AFTER`."""
        table: dict = {}
        for (name, formulation), result in self.runs.items():
            values = _rmse(self.simulation, result)
            table.setdefault(name, {})[formulation] = dict(zip(fivebar.QUANTITIES, map(float, values), strict=True))
        return table


def _rmse(simulation: fivebar.FiveBarSimulation, result: EstimationResult) -> np.ndarray:
    window = simulation.t > RMSE_AFTER
    return np.sqrt(np.mean((result.estimates[window] - simulation.truth[window]) ** 2, axis=0))


def _both_formulations(simulation: fivebar.FiveBarSimulation, name: str) -> dict[str, EstimationResult]:
    return {
        formulation: estimate(
            "fivebar", name, formulation, t=simulation.t, z=simulation.measurements, u=simulation.inputs
        )
        for formulation in FORMULATIONS
    }


def run(seed: int = 1, seeds: int = SEEDS) -> FiveBarReproduction:
    """Simulate the paper's scenario and run every filter in both formulations on the same data;
    then repeat on ``seeds`` noise seeds (``seed``, ``seed + 1``, ...) for the ratio's spread."""
    simulation = fivebar.simulate(seed=seed)
    runs = {}
    ratios: dict[str, list] = {name: [] for name in FILTERS}
    for offset in progress(range(seeds), "five-bar seeds"):
        draw = simulation if offset == 0 else fivebar.simulate(seed=seed + offset)
        indices = [fivebar.QUANTITIES.index(q) for q in DERIVED]
        for name in FILTERS:
            results = _both_formulations(draw, name)
            if offset == 0:
                runs.update({(name, formulation): result for formulation, result in results.items()})
            paper, consistent = (_rmse(draw, results[f])[indices] for f in FORMULATIONS)
            ratios[name].append(paper / consistent)
    return FiveBarReproduction(simulation, runs, {name: np.array(r) for name, r in ratios.items()})


def metrics(reproduction: FiveBarReproduction) -> dict:
    """The content of ``metrics.json``."""
    rmse = reproduction.rmse()
    sim = reproduction.simulation
    return {
        "scenario": {
            "seed": sim.seed,
            "rows": len(sim.t),
            "sample_period": fivebar.PAPER["sample_period"],
            "rmse_after_s": RMSE_AFTER,
        },
        "rmse": rmse,
        "paper_over_consistent_rmse": {
            name: {q: rmse[name]["paper"][q] / rmse[name]["consistent"][q] for q in DERIVED} for name in FILTERS
        },
        "paper_over_consistent_rmse_over_seeds": {
            name: {
                q: {
                    "seeds": int(ratios.shape[0]),
                    "median": float(np.median(ratios[:, i])),
                    "min": float(ratios[:, i].min()),
                    "max": float(ratios[:, i].max()),
                }
                for i, q in enumerate(DERIVED)
            }
            for name, ratios in reproduction.seed_ratios.items()
        },
        "diagnostics": {
            name: {formulation: reproduction.runs[(name, formulation)].diagnostics for formulation in FORMULATIONS}
            for name in FILTERS
        },
        "mean_nis": {
            name: {
                formulation: float(np.nanmean(reproduction.runs[(name, formulation)].nis))
                for formulation in FORMULATIONS
            }
            for name in FILTERS
        },
    }


def write(reproduction: FiveBarReproduction, output_dir: Path) -> dict:
    """Write the figures, ``metrics.json`` and ``report.md`` into ``output_dir``; returns the
    metrics. ``report.md`` is this paper's alone; ``fastarm reproduce all`` writes the combined one."""
    output_dir.mkdir(parents=True, exist_ok=True)
    for stem, quantity, title in FIGURES:
        plot_estimates(reproduction.simulation, reproduction.runs, quantity, title, output_dir / f"fivebar_{stem}.png")
    result = metrics(reproduction)
    write_metrics_and_report(output_dir, result, report_markdown(result, prefix=""))
    return result


def report_markdown(result: dict, prefix: str) -> str:
    """The five-bar section of a report; figure paths get ``prefix``."""
    rmse = result["rmse"]
    lines = [
        "# Five-bar flexible-joint robot: EKF and UKF estimation of acceleration and jerk",
        "",
        f"Paper scenario (Tables 1-2, x0, P0, Q, R of (3.6)-(3.8), α = 0.001, β = 2, κ = 0), "
        f"{result['scenario']['rows']} rows of {result['scenario']['sample_period'] * 1000:.0f} ms, "
        f"noise seed {result['scenario']['seed']}. RMSE over t > {result['scenario']['rmse_after_s']:g} s "
        "against the simulated truth. `paper`: the 12-state model (2.5); `consistent`: 8 states with "
        "acceleration and jerk computed from the state.",
        "",
        "| filter | formulation | q_l1 [rad] | dq_l1 [rad/s] | ddq_l1 [rad/s²] | ddq_l2 [rad/s²] "
        "| dddq_l1 [rad/s³] | dddq_l2 [rad/s³] | repairs |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in FILTERS:
        for formulation in FORMULATIONS:
            r = rmse[name][formulation]
            repairs = result["diagnostics"][name][formulation]["repairs"]
            lines.append(
                f"| {name} | {formulation} | {r['q_l1']:.4f} | {r['dq_l1']:.3f} | {r['ddq_l1']:.2f} "
                f"| {r['ddq_l2']:.2f} | {r['dddq_l1']:.1f} | {r['dddq_l2']:.1f} | {repairs} |"
            )
    lines += ["", "RMSE ratio paper / consistent (above 1: the consistent formulation estimates better):", ""]
    lines += ["| filter | ddq_l1 | ddq_l2 | dddq_l1 | dddq_l2 |", "|---|---|---|---|---|"]
    for name, ratios in result["paper_over_consistent_rmse"].items():
        lines.append(f"| {name} | " + " | ".join(f"{ratios[q]:.1f}×" for q in DERIVED) + " |")
    spread = result["paper_over_consistent_rmse_over_seeds"]
    seeds = next(iter(next(iter(spread.values())).values()))["seeds"]
    lines += ["", f"The same ratio over {seeds} noise seeds, median [min, max]:", ""]
    lines += ["| filter | ddq_l1 | ddq_l2 | dddq_l1 | dddq_l2 |", "|---|---|---|---|---|"]
    for name, by_quantity in spread.items():
        cells = (f"{v['median']:.1f}× [{v['min']:.1f}, {v['max']:.1f}]" for v in by_quantity.values())
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [""]
    for stem, _quantity, title in FIGURES:
        lines += [f"![{title}]({prefix}fivebar_{stem}.png)", ""]
    return "\n".join(lines)
