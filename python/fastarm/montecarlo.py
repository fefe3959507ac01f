"""Monte Carlo studies: many seeded noise draws of a paper scenario, every requested filter on
each, reduced to RMSE and NEES statistics per quantity.

The runs are the Rust core's (``crates/fastarm-core/src/sim/monte_carlo.rs``), in parallel on
all cores (rayon; ``RAYON_NUM_THREADS`` limits the threads). This module validates the
request, calls the core chunk by chunk so that a progress bar can follow, and packs the result.

What is computed (five-bar paper scenario, 715 rows of 14 ms, the paper's settings):

- run ``i`` draws its measurement noise from seed ``seed + i``, exactly as
  ``fastarm.simulate(seed=seed + i)``; the truth (no process noise, the paper's x0) is the
  same for every run;
- per run and case (filter x formulation), over the rows with t > 1 s: the RMSE of each of the
  12 quantities, the mean NEES of the filter's state (12 entries for the paper formulation,
  true acceleration and jerk standing for x9..x12; 8 for the consistent one), and the fraction
  of rows whose NEES lies inside the two-sided 95 % interval of chi-square(n);
- over runs: the mean and the 5th, 50th and 95th percentiles of each per-run RMSE and of the
  per-run mean NEES (so ``nees.mean`` is the mean over runs and rows), and the mean of the
  inside fractions. The reduction is sequential in run order: the result is bit-for-bit the
  same for any number of threads and any chunking.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from . import _core, fivebar
from .errors import InputError
from .estimation import FILTERS, ROBOTS
from .estimation import PAPER_MEASURED as FORMULATIONS
from .progress import progress

__all__ = ["MODELS", "FILTERS", "MAX_RUNS", "FORMULATIONS", "CaseStatistics", "MonteCarloResult", "run", "add_command"]

MODELS = ROBOTS
EVALUATE_AFTER = 1.0
"""RMSE and NEES are taken over t > 1 s."""
MAX_RUNS = 10_000_000
"""The most runs one study takes: each run keeps its RMSE and NEES per case (about 100 bytes)."""
_SEED_LIMIT = 2**64


@dataclass(frozen=True)
class CaseStatistics:
    """One filter in one formulation, over all runs.

    Attributes
    ----------
    filter, formulation: the case.
    states: size of the filter's state (the NEES degrees of freedom).
    rmse: per statistic (``mean``, ``p05``, ``p50``, ``p95`` over runs), a (12,) array of the
        per-run RMSE over t > 1 s of :data:`fastarm.fivebar.QUANTITIES`.
    nees: ``mean`` (over runs and rows), ``p05``, ``p50``, ``p95`` (of the per-run means).
    nees_inside_95: fraction of all (run, row) NEES values inside ``nees_interval_95``, the
        two-sided 95 % interval of chi-square(states); 0.95 for a consistent filter.
    repairs: covariance repairs over all runs.
    """

    filter: str
    formulation: str
    states: int
    rmse: dict[str, np.ndarray]
    nees: dict[str, float]
    nees_inside_95: float
    nees_interval_95: tuple[float, float]
    repairs: int

    def rmse_of(self, quantity: str, statistic: str = "mean") -> float:
        """One RMSE statistic of one quantity, e.g. ``rmse_of("dddq_l1", "p95")``."""
        if statistic not in self.rmse:
            raise InputError(f"unknown statistic {statistic!r}; choose one of: {', '.join(self.rmse)}")
        return float(self.rmse[statistic][_quantity_index(quantity)])


@dataclass(frozen=True)
class MonteCarloResult:
    """A Monte Carlo study.

    Attributes
    ----------
    model: ``"fivebar"``.
    runs, seed: number of runs; run ``i`` used noise seed ``seed + i``.
    rows, evaluated_rows: rows per run (715) and rows with t > 1 s (643).
    cases: per ``(filter, formulation)``, its :class:`CaseStatistics`, in request order.
    rmse_per_run: (runs, cases, 12) per-run RMSE, cases in the order of ``cases``.
    nees_per_run: (runs, cases) per-run mean NEES.
    elapsed_s: wall time of the runs.
    threads: worker threads used (rayon).
    """

    model: str
    runs: int
    seed: int
    rows: int
    evaluated_rows: int
    cases: dict[tuple[str, str], CaseStatistics]
    rmse_per_run: np.ndarray = field(repr=False)
    nees_per_run: np.ndarray = field(repr=False)
    elapsed_s: float
    threads: int

    def case(self, filter: str, formulation: str) -> CaseStatistics:
        """The statistics of one case."""
        try:
            return self.cases[(filter, formulation)]
        except KeyError:
            known = ", ".join(f"{a}/{b}" for a, b in self.cases)
            raise InputError(f"no case {filter}/{formulation} in this study; it has: {known}") from None

    def to_dict(self) -> dict:
        """JSON-ready content: ``cases.<filter>.<formulation>.rmse.<statistic>.<quantity>``, etc."""
        cases: dict = {}
        for (name, formulation), c in self.cases.items():
            cases.setdefault(name, {})[formulation] = {
                "states": c.states,
                "rmse": {s: dict(zip(fivebar.QUANTITIES, map(float, v), strict=True)) for s, v in c.rmse.items()},
                "nees": {
                    **{k: float(v) for k, v in c.nees.items()},
                    "inside_95": c.nees_inside_95,
                    "interval_95": list(c.nees_interval_95),
                },
                "repairs": c.repairs,
            }
        return {
            "model": self.model,
            "scenario": "paper",
            "runs": self.runs,
            "seed": self.seed,
            "seeds": f"run i uses noise seed {self.seed} + i",
            "rows": self.rows,
            "evaluated_rows": self.evaluated_rows,
            "evaluate_after_s": EVALUATE_AFTER,
            "elapsed_s": self.elapsed_s,
            "threads": self.threads,
            "definitions": {
                "rmse": "per run: root mean square error over the rows with t > 1 s; mean/p05/p50/p95: over runs",
                "nees": "per run: mean over the rows with t > 1 s of (x - x_hat)' P^-1 (x - x_hat) of the "
                "filter's state; mean/p05/p50/p95: over runs",
                "nees.inside_95": "fraction of all (run, row) NEES values inside interval_95, the two-sided "
                "95 % interval of chi-square(states)",
            },
            "cases": cases,
        }

    def table(self) -> str:
        """A text table: mean RMSE of acceleration and jerk, NEES, repairs per case."""
        derived = ("ddq_l1", "ddq_l2", "dddq_l1", "dddq_l2")
        header = f"{'filter':<13}{'formulation':<12}" + "".join(f"{q:>10}" for q in derived)
        header += f"{'NEES':>9}{'n':>4}{'in 95%':>8}{'repairs':>9}"
        lines = [
            f"RMSE over t > {EVALUATE_AFTER:g} s, mean of {self.runs} runs "
            f"(seeds {self.seed}..{self.seed + self.runs - 1})",
            header,
        ]
        for (name, formulation), c in self.cases.items():
            row = f"{name:<13}{formulation:<12}" + "".join(f"{c.rmse_of(q):>10.4g}" for q in derived)
            row += f"{c.nees['mean']:>9.3f}{c.states:>4}{100 * c.nees_inside_95:>7.1f}%{c.repairs:>9}"
            lines.append(row)
        lines.append(f"{self.runs} runs in {self.elapsed_s:.2f} s on {self.threads} threads")
        return "\n".join(lines)


def run(
    model: str = "fivebar",
    runs: int = 1000,
    filters: Sequence[str] = ("ekf", "ukf"),
    formulations: Sequence[str] = ("paper", "consistent"),
    seed: int = 1,
    *,
    chunk: int | None = None,
    params: fivebar.ParameterSource = None,
    show_progress: bool = True,
) -> MonteCarloResult:
    """Run a Monte Carlo study of the paper scenario on all cores.

    Parameters
    ----------
    model: ``"fivebar"``.
    runs: number of runs (>= 1).
    filters: some of :data:`FILTERS`, each once.
    formulations: some of :data:`FORMULATIONS`, each once.
    seed: noise seed of run 0 (run ``i`` uses ``seed + i``), a non-negative integer.
    chunk: runs per call into the core (the progress bar's step); the result does not depend
        on it. Default: enough for every thread to stay busy, about 100 steps in all.
    params: five-bar parameters, as for :func:`fastarm.fivebar.parameters`.
    show_progress: show a progress bar (only on a terminal).

    Raises :class:`fastarm.InputError` for a bad argument, :class:`fastarm.NumericalError` if
    a filter fails (naming the run, its seed and the case).
    """
    if model not in MODELS:
        raise InputError(f"unknown model {model!r}; known models: {', '.join(MODELS)}")
    runs = _positive_integer("runs", runs)
    if runs > MAX_RUNS:
        raise InputError(
            f"runs = {runs}: more than {MAX_RUNS}, whose per-run results alone would fill the memory; run the study "
            "in parts with other seeds"
        )
    filters = _names("filter", filters, FILTERS)
    formulations = _names("formulation", formulations, FORMULATIONS)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed = {seed!r}: must be a non-negative integer")
    seed = int(seed)
    if seed + runs - 1 >= _SEED_LIMIT:
        raise InputError(f"seed {seed} + {runs} runs exceeds the 64-bit seed range")
    threads = _threads()
    chunk = max(4 * threads, math.ceil(runs / 100)) if chunk is None else _positive_integer("chunk", chunk)
    study = _core.FiveBarMonteCarlo(list(filters), list(formulations), seed, fivebar.parameters(params))
    rows, evaluated_rows = study.rows
    chunks = []
    started = time.perf_counter()
    description = f"Monte Carlo {'/'.join(filters)}"
    runs_iterable = progress(range(runs), description, total=runs) if show_progress else range(runs)
    for index in runs_iterable:
        if index % chunk == 0:
            chunks.append(study.run_chunk(index, min(index + chunk, runs)))
    elapsed = time.perf_counter() - started
    summary = study.summarise(chunks)
    cases = {}
    for c in summary["cases"]:
        cases[(c["filter"], c["formulation"])] = CaseStatistics(
            filter=c["filter"],
            formulation=c["formulation"],
            states=int(c["states"]),
            rmse={k: np.asarray(v) for k, v in c["rmse"].items()},
            nees={k: float(c["nees"][k]) for k in ("mean", "p05", "p50", "p95")},
            nees_inside_95=float(c["nees"]["inside_95"]),
            nees_interval_95=(float(c["nees"]["interval_95"][0]), float(c["nees"]["interval_95"][1])),
            repairs=int(c["repairs"]),
        )
    return MonteCarloResult(
        model=model,
        runs=runs,
        seed=seed,
        rows=int(rows),
        evaluated_rows=int(evaluated_rows),
        cases=cases,
        rmse_per_run=np.concatenate([c.rmse() for c in chunks]),
        nees_per_run=np.concatenate([c.nees_mean() for c in chunks]),
        elapsed_s=elapsed,
        threads=threads,
    )


def _threads() -> int:
    """rayon's thread count: ``RAYON_NUM_THREADS`` if set to a positive number, else the cores."""
    try:
        requested = int(os.environ.get("RAYON_NUM_THREADS", "0"))
    except ValueError:
        requested = 0
    return requested if requested > 0 else (os.cpu_count() or 1)


def _positive_integer(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} = {value!r}: must be a positive integer")
    return int(value)


def _names(kind: str, values, allowed: Sequence[str]) -> tuple[str, ...]:
    if isinstance(values, str):
        values = [values]
    values = tuple(values)
    if not values:
        raise InputError(f"no {kind} given; choose from: {', '.join(allowed)}")
    for value in values:
        if value not in allowed:
            raise InputError(f"unknown {kind} {value!r}; choose from: {', '.join(allowed)}")
    repeated = sorted({v for v in values if values.count(v) > 1})
    if repeated:
        raise InputError(f"{kind} {repeated[0]!r} is given twice")
    return values


def _quantity_index(quantity: str) -> int:
    try:
        return fivebar.QUANTITIES.index(quantity)
    except ValueError:
        raise InputError(f"unknown quantity {quantity!r}; choose one of: {', '.join(fivebar.QUANTITIES)}") from None


# Command line ---------------------------------------------------------------------------------


def add_command(commands) -> None:
    """Add ``fastarm montecarlo`` to the ``commands`` subparsers of the ``fastarm`` parser."""
    parser = commands.add_parser(
        "montecarlo",
        help="Monte Carlo study of a paper scenario: RMSE and NEES statistics over seeded runs",
        description="Run the five-bar paper scenario RUNS times (run i with measurement noise seed SEED + i, in "
        "parallel on all cores; RAYON_NUM_THREADS limits the threads), run every requested filter in every "
        "requested formulation on each, and reduce per quantity: RMSE over t > 1 s (mean and 5/50/95th "
        "percentiles over runs) and the NEES of the state (mean over runs and rows, fraction inside the 95 % "
        "chi-square interval). Prints a table; --json writes every statistic. The result does not depend on "
        "the number of threads.",
    )
    parser.add_argument("model", choices=list(MODELS), help="robot model")
    parser.add_argument("--runs", default="1000", metavar="N", help="number of runs (default %(default)s)")
    parser.add_argument(
        "--filter",
        default="ekf,ukf",
        metavar="F,F",
        help=f"comma-separated filters from {', '.join(FILTERS)} "
        "(default %(default)s; ukf is the paper's augmented UKF)",
    )
    parser.add_argument(
        "--formulation",
        default="paper,consistent",
        metavar="F,F",
        help="comma-separated formulations from paper, consistent (default %(default)s)",
    )
    parser.add_argument("--seed", default="1", metavar="S", help="noise seed of run 0 (default %(default)s)")
    parser.add_argument("--json", metavar="FILE", help="write the statistics as JSON (atomically)")
    parser.set_defaults(run=_run_command)


def _list_option(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def _run_command(args) -> int:
    from .cli import integer_option
    from .io.atomic import atomic_output, check_folder

    if args.json:
        check_folder(args.json)
    result = run(
        args.model,
        runs=integer_option("runs", args.runs),
        filters=_list_option(args.filter),
        formulations=_list_option(args.formulation),
        seed=integer_option("seed", args.seed),
    )
    print(result.table())
    if args.json:
        with atomic_output(args.json) as stream:
            json.dump(result.to_dict(), stream, indent=2)
            stream.write("\n")
        print(f"wrote {args.json}")
    return 0
