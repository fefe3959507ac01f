"""Parameter sweeps of the PAR2 closed loop beyond the paper: higher accelerations, payloads,
parameter error, encoder resolution, observer ε and gains, with seeded repetitions, run on all
local cores or on a Dask distributed cluster, resumable, results in a Parquet dataset.

A sweep file (TOML)::

    name = "acceleration_payload"      # optional, for the report
    controllers = ["pd", "dm"]         # from fastarm.control.CONTROLLERS
    observers = ["model-based"]        # from fastarm.control.VELOCITY_SOURCES
    repetitions = 5                    # repetition r uses encoder-noise seed `seed + r`
    seed = 1                           # default 1
    cycles = 3                         # pick-and-place periods per run, default 3
    position_noise = 1e-5              # encoder noise standard deviation (rad), default 1e-5
    metrics = ["peak_to_peak_deg", "stop_peak_to_peak_deg"]   # default: all of METRICS

    [axes]                             # each a list or {start, stop, num}; omitted = default
    acceleration_g = [20, 40, 60]      # peak Cartesian acceleration, G = 9.81 m/s² (default 20)
    payload_kg = [0, 0.025, 0.05]      # extra platform mass (kg, default 0)
    parameter_error = {start = -0.3, stop = 0.3, num = 3}  # nominal model masses × (1 + e)

One task is one point of the axes' grid × controller × observer × repetition; its id is a hash
of everything that determines its result, so a rerun skips the tasks whose file exists and a
task's result does not depend on where it ran. Results come back to the submitting process,
which writes one Parquet file per task (atomically) into the output folder: workers need no
shared file system.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DataError, FastarmError, InputError

__all__ = [
    "AXES",
    "METRICS",
    "BACKENDS",
    "G",
    "MAX_TASKS",
    "SweepSpec",
    "load",
    "parse",
    "tasks",
    "task_id",
    "run_task",
    "run",
    "read_results",
    "add_command",
]

G = 9.81
"""Standard gravity of the acceleration axis (m/s²), as Table I's 20 G = 196.2 m/s²."""

AXES = {
    "acceleration_g": "peak Cartesian acceleration of the cycle in G (default 20, Table I)",
    "velocity": "peak Cartesian speed of the cycle in m/s (default 8, Table I)",
    "period": "cycle period in s (default 0.4)",
    "payload_kg": "extra platform mass in kg, added to M_p (default 0)",
    "parameter_error": "relative error e of the nominal model: its M1, M2, M_p, J_rotor are the plant's × (1 + e) "
    "(default 0)",
    "encoder_counts": "encoder counts per motor revolution (default 2^17)",
    "observer_epsilon": "high-gain observer ε in s (default 0.002)",
    "kp": "PD proportional gain (default Table II's)",
    "kd": "PD derivative gain (default Table II's)",
    "feedback_gain": "dual-mode feedback gain (default the project's)",
}
"""Sweep axes and their meaning; an axis not given keeps its default."""

METRICS = (
    "error_min_deg",
    "error_max_deg",
    "stop_min_deg",
    "stop_max_deg",
    "peak_to_peak_deg",
    "stop_peak_to_peak_deg",
    "rms_error_deg",
    "max_abs_torque",
    "max_abs_velocity",
    "admissible",
    "saturation_events",
    "mean_torque_increment",
)
"""Per-task metrics: Table III's error peaks and stop errors (min, max, degrees), their
peak-to-peak, the RMS of q_d − q over the run (degrees, computed in the Rust binding), the largest
|τ| (N m) and |q̇| (rad/s), torque-speed admissibility, saturated samples, chattering indicator."""

BACKENDS = ("local", "dask")
DEFAULT_POSITION_NOISE = 1e-5
"""Default encoder noise (rad) on top of quantization: small (0.1 % of a Table III error) but
enough for the seeded repetitions to differ."""

MAX_TASKS = 1_000_000
"""The most tasks a sweep runs unless told otherwise (``max_tasks``, ``--max-tasks``): each task
is a closed-loop run of seconds and a result file, and the task list is built before the first
runs, so a sweep file that asks for more is refused before anything is allocated."""

_TOP_KEYS = {"name", "controllers", "observers", "repetitions", "seed", "cycles", "position_noise", "metrics", "axes"}
_INTEGER_AXES = {"encoder_counts"}
_SCHEMA_VERSION = 1


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: axes (name → tuple of values, only the given ones), controllers,
    observers, repetitions, base seed, cycles, encoder noise and the metrics to keep."""

    name: str
    axes: dict[str, tuple[float, ...]]
    controllers: tuple[str, ...]
    observers: tuple[str, ...]
    repetitions: int
    seed: int
    cycles: int
    position_noise: float
    metrics: tuple[str, ...]

    @property
    def task_count(self) -> int:
        return (
            math.prod(len(v) for v in self.axes.values())
            * len(self.controllers)
            * len(self.observers)
            * self.repetitions
        )


def load(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate a sweep TOML file (errors name the file and the key)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: cannot read sweep file ({error})") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise DataError(f"{path}: not valid TOML ({error})") from None
    try:
        return parse(document, default_name=path.stem)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None


def _names(document: dict, key: str, allowed, default=None) -> tuple[str, ...]:
    value = document.get(key, default)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise InputError(f"'{key}' must be a non-empty list of names from: {', '.join(allowed)}")
    unknown = [v for v in value if v not in allowed]
    if unknown:
        raise InputError(f"'{key}': unknown {', '.join(repr(v) for v in unknown)}; choose from: {', '.join(allowed)}")
    if len(set(value)) != len(value):
        raise InputError(f"'{key}' lists a name twice")
    return tuple(value)


def _integer(document: dict, key: str, default: int, minimum: int) -> int:
    value = document.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"'{key}' = {value!r}: must be a whole number >= {minimum}")
    return value


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{what} = {value!r}: must be a finite number")
    return float(value)


def _axis(name: str, value) -> tuple[float, ...]:
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"start", "stop", "num"})
        missing = sorted({"start", "stop", "num"} - set(value))
        if unknown or missing:
            raise InputError(
                f"axis '{name}': a range is {{start, stop, num}}"
                + (f"; unknown key(s) {', '.join(unknown)}" if unknown else "")
                + (f"; missing {', '.join(missing)}" if missing else "")
            )
        num = value["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(f"axis '{name}': num = {num!r} must be a whole number >= 1")
        if num > MAX_TASKS:
            raise InputError(f"axis '{name}': num = {num} points, more than a sweep's {MAX_TASKS} tasks")
        start, stop = _number(value["start"], f"axis '{name}' start"), _number(value["stop"], f"axis '{name}' stop")
        values = [float(v) for v in np.linspace(start, stop, num)]
    elif isinstance(value, list) and value:
        values = [_number(v, f"axis '{name}' value") for v in value]
    else:
        raise InputError(f"axis '{name}' must be a non-empty list of numbers or {{start, stop, num}}")
    if len(set(values)) != len(values):
        raise InputError(f"axis '{name}' has a repeated value")
    if name in _INTEGER_AXES:
        if any(v != round(v) for v in values):
            raise InputError(f"axis '{name}' must hold whole numbers")
    if name == "payload_kg":
        if any(v < 0 for v in values):
            raise InputError(f"axis '{name}': a payload must be >= 0 kg")
    elif name == "parameter_error":
        if any(v <= -1 for v in values):
            raise InputError(f"axis '{name}': a relative error must be > -1")
    elif any(v <= 0 for v in values):
        raise InputError(f"axis '{name}': values must be positive")
    return tuple(values)


def parse(document: dict, default_name: str = "sweep") -> SweepSpec:
    """Validate a parsed sweep document (see the module's docstring)."""
    from .control import CONTROLLERS, VELOCITY_SOURCES

    unknown = sorted(set(document) - _TOP_KEYS)
    if unknown:
        raise InputError(
            f"unknown key(s) {', '.join(repr(k) for k in unknown)}; allowed: {', '.join(sorted(_TOP_KEYS))}"
        )
    name = document.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise InputError("'name' must be a non-empty string")
    axes_table = document.get("axes", {})
    if not isinstance(axes_table, dict):
        raise InputError("'axes' must be a table")
    unknown = sorted(set(axes_table) - set(AXES))
    if unknown:
        raise InputError(f"unknown axis {', '.join(repr(k) for k in unknown)}; axes: {', '.join(AXES)}")
    axes = {name_: _axis(name_, axes_table[name_]) for name_ in AXES if name_ in axes_table}
    noise = _number(document.get("position_noise", DEFAULT_POSITION_NOISE), "'position_noise'")
    if noise < 0:
        raise InputError(f"'position_noise' = {noise}: must be >= 0 (0: quantization only)")
    return SweepSpec(
        name=name,
        axes=axes,
        controllers=_names(document, "controllers", CONTROLLERS, ["pd", "dm"]),
        observers=_names(document, "observers", VELOCITY_SOURCES, ["model-based"]),
        repetitions=_integer(document, "repetitions", 1, 1),
        seed=_integer(document, "seed", 1, 0),
        cycles=_integer(document, "cycles", 3, 1),
        position_noise=noise,
        metrics=_names(document, "metrics", METRICS, list(METRICS)),
    )


def tasks(spec: SweepSpec) -> list[dict]:
    """Every task of the sweep, in a fixed order; each a flat dict with its ``task_id``."""
    names = list(spec.axes)
    out = []
    for values in itertools.product(*(spec.axes[n] for n in names)):
        point: dict[str, float | None] = {n: None for n in AXES}
        point.update(zip(names, values, strict=True))
        for controller, observer, repetition in itertools.product(
            spec.controllers, spec.observers, range(spec.repetitions)
        ):
            task = {
                **point,
                "controller": controller,
                "observer": observer,
                "repetition": repetition,
                "seed": spec.seed + repetition,
                "cycles": spec.cycles,
                "position_noise": spec.position_noise,
                "metrics": list(spec.metrics),
            }
            task["task_id"] = task_id(task)
            out.append(task)
    return out


def task_id(task: dict) -> str:
    """A hash of everything that determines a task's result (and the schema's version)."""
    content = {k: v for k, v in task.items() if k != "task_id"}
    text = json.dumps({"schema": _SCHEMA_VERSION, **content}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def run_task(task: dict) -> dict:
    """Run one task's closed loop; returns the flat row (the task's settings and its metrics)."""
    from . import control, par2

    params = None
    if task["payload_kg"]:
        params = {"M_p": par2.parameters()["M_p"] + task["payload_kg"]}
    error = task["parameter_error"]
    acceleration = task["acceleration_g"]
    result = control.closed_loop(
        task["controller"],
        task["observer"],
        cycles=task["cycles"],
        position_noise=task["position_noise"] or None,
        seed=task["seed"],
        params=params,
        max_acceleration=None if acceleration is None else acceleration * G,
        max_velocity=task["velocity"],
        period=task["period"],
        encoder_counts=task["encoder_counts"],
        observer_epsilon=task["observer_epsilon"],
        nominal_scale=None if error is None else 1.0 + error,
        kp=task["kp"],
        kd=task["kd"],
        feedback_gain=task["feedback_gain"],
    )
    m = result.metrics
    values = {
        "error_min_deg": m["error_peaks_deg"][0],
        "error_max_deg": m["error_peaks_deg"][1],
        "stop_min_deg": m["stop_errors_deg"][0],
        "stop_max_deg": m["stop_errors_deg"][1],
        "peak_to_peak_deg": m["peak_to_peak_deg"],
        "stop_peak_to_peak_deg": m["stop_peak_to_peak_deg"],
        "rms_error_deg": m["rms_error_deg"],
        "max_abs_torque": m["max_abs_torque"],
        "max_abs_velocity": m["max_abs_velocity"],
        "admissible": bool(m["admissible"]),
        "saturation_events": int(m["saturation_events"]),
        "mean_torque_increment": m["mean_torque_increment"],
    }
    row = {k: v for k, v in task.items() if k != "metrics"}
    row.update({k: values[k] for k in task["metrics"]})
    return row


def _schema(metrics):
    import pyarrow as pa

    fields = [pa.field("task_id", pa.string())]
    fields += [pa.field(n, pa.float64()) for n in AXES]
    fields += [
        pa.field("controller", pa.string()),
        pa.field("observer", pa.string()),
        pa.field("repetition", pa.int64()),
        pa.field("seed", pa.int64()),
        pa.field("cycles", pa.int64()),
        pa.field("position_noise", pa.float64()),
    ]
    types = {"admissible": pa.bool_(), "saturation_events": pa.int64()}
    fields += [pa.field(n, types.get(n, pa.float64())) for n in METRICS if n in metrics]
    return pa.schema(fields)


def _write_row(folder: Path, row: dict, metrics) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .io.atomic import atomic_output

    schema = _schema(metrics)
    table = pa.Table.from_pylist([{n: row.get(n) for n in schema.names}], schema=schema)
    with atomic_output(folder / f"{row['task_id']}.parquet", "wb") as stream:
        pq.write_table(table, stream)


def _preflight(spec: SweepSpec) -> None:
    """Check every cycle of the sweep once, so that an infeasible one fails before any run."""
    from . import par2

    keys = ("acceleration_g", "velocity", "period")
    for values in itertools.product(*(spec.axes.get(k, (None,)) for k in keys)):
        a, v, period = values
        try:
            par2.trajectory(
                0.01, max_acceleration=None if a is None else a * G, max_velocity=v, period=period, cycles=1
            )
        except FastarmError as error:
            raise type(error)(f"cycle with acceleration {a} G, velocity {v} m/s, period {period} s: {error}") from None


@dataclass(frozen=True)
class SweepRun:
    """What :func:`run` did: tasks in the sweep, tasks run now, tasks skipped (already done)."""

    total: int
    ran: int
    skipped: int
    output: Path


def run(
    spec: SweepSpec,
    output: str | os.PathLike[str],
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    max_tasks: int = MAX_TASKS,
) -> SweepRun:
    """Run the sweep's tasks whose result file is not in ``output`` yet, on ``backend``
    (``local``: a process pool on ``workers`` cores, default all; ``dask``: the cluster at
    ``address``, or a local cluster of ``workers`` (default 2) single-threaded worker processes).
    A sweep of more than ``max_tasks`` tasks is an :class:`fastarm.InputError`, before any
    work."""
    from .progress import progress

    if spec.task_count > max_tasks:
        raise InputError(
            f"sweep {spec.name}: {spec.task_count} tasks (axes × controllers × observers × repetitions) exceed the "
            f"limit of {max_tasks}; shrink the sweep, or raise the limit with --max-tasks N (max_tasks=N)"
        )
    if backend not in BACKENDS:
        raise InputError(f"unknown backend '{backend}'; choose one of: {', '.join(BACKENDS)}")
    if workers is not None and workers < 1:
        raise InputError(f"workers = {workers}: must be >= 1")
    folder = Path(output)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise DataError(f"{folder}: cannot create the output folder ({error.strerror})") from None
    _preflight(spec)
    everything = tasks(spec)
    pending = [t for t in everything if not (folder / f"{t['task_id']}.parquet").exists()]
    _write_manifest(folder, spec, everything)
    if pending:
        if backend == "local":
            _run_local(pending, folder, spec, workers, progress)
        else:
            _run_dask(pending, folder, spec, address, workers, progress)
    return SweepRun(len(everything), len(pending), len(everything) - len(pending), folder)


def _write_manifest(folder: Path, spec: SweepSpec, everything: list[dict]) -> None:
    from .io.atomic import atomic_output

    manifest = {
        "name": spec.name,
        "axes": {k: list(v) for k, v in spec.axes.items()},
        "controllers": list(spec.controllers),
        "observers": list(spec.observers),
        "repetitions": spec.repetitions,
        "seed": spec.seed,
        "cycles": spec.cycles,
        "position_noise": spec.position_noise,
        "metrics": list(spec.metrics),
        "tasks": [t["task_id"] for t in everything],
    }
    with atomic_output(folder / "sweep.json") as stream:
        json.dump(manifest, stream, indent=1)


def _run_local(pending, folder, spec, workers, progress) -> None:
    import multiprocessing

    count = workers or os.cpu_count() or 1
    # spawn, not fork: the caller may hold threads (BLAS, JAX, a Dask client) that fork would copy mid-state.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(count, len(pending)), mp_context=context) as pool:
        futures = [pool.submit(run_task, t) for t in pending]
        for future in progress(
            as_completed(futures), f"sweep {spec.name} (local, {count} processes)", total=len(futures)
        ):
            _write_row(folder, future.result(), spec.metrics)


def _run_dask(pending, folder, spec, address, workers, progress) -> None:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError:
        raise InputError("the dask backend needs Dask distributed: pip install 'fastarm[sweep]'") from None
    cluster = None
    try:
        if address:
            try:
                client = Client(address, timeout="10s")
            except (OSError, TimeoutError) as error:
                raise InputError(f"cannot connect to the Dask scheduler at {address} ({error})") from None
        else:
            cluster = LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        with client:
            futures = client.map(run_task, pending, key=[f"fastarm-sweep-{t['task_id']}" for t in pending], pure=False)
            where = address or f"local cluster, {workers or 2} workers"
            for future in progress(dask_completed(futures), f"sweep {spec.name} (dask, {where})", total=len(futures)):
                _write_row(folder, future.result(), spec.metrics)
                future.release()
    finally:
        if cluster is not None:
            cluster.close()


def read_results(folder: str | os.PathLike[str]):
    """The sweep results of ``folder`` (the tasks its ``sweep.json`` lists that are done), as a
    pyarrow Table sorted by task id."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(folder)
    try:
        manifest = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise DataError(f"{folder}: not a sweep result folder (sweep.json: {error})") from None
    files = [folder / f"{task}.parquet" for task in manifest["tasks"]]
    done = [f for f in files if f.exists()]
    if not done:
        raise DataError(f"{folder}: no completed task")
    try:
        table = pa.concat_tables([pq.read_table(f) for f in done])
    except (OSError, pa.ArrowException) as error:
        raise DataError(f"{folder}: cannot read the results ({error})") from None
    return table.sort_by("task_id")


def add_command(commands) -> None:
    """Add ``fastarm sweep`` to the ``commands`` subparsers of the ``fastarm`` parser."""
    parser = commands.add_parser(
        "sweep",
        help="sweep the PAR2 closed loop over accelerations, payloads, parameter error, ...",
        description="Run the sweep of FILE (TOML: axes, controllers, observers, repetitions, metrics; see "
        "docs/sweeps.md): every point x controller x observer x repetition is one closed-loop task. "
        "local runs them on all cores; dask submits them to a Dask distributed scheduler (--address) or to a local "
        "cluster it starts. One Parquet file per task in the output folder; a rerun skips completed tasks. Results "
        "do not depend on the backend.",
    )
    parser.add_argument("file", type=Path, help="sweep definition (.toml)")
    parser.add_argument("--backend", choices=BACKENDS, default="local", help="where tasks run (default %(default)s)")
    parser.add_argument(
        "--address",
        metavar="ADDR",
        help="dask only: scheduler address, e.g. tcp://host:8786 (default: start a local cluster)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local: processes (default: all cores); dask without "
        "--address: worker processes of the local cluster (default 2)",
    )
    parser.add_argument("--output", "-o", type=Path, help="result folder (default results/sweeps/<file name>)")
    parser.add_argument(
        "--max-tasks",
        type=int,
        default=MAX_TASKS,
        metavar="N",
        help="refuse a sweep of more tasks than N (default %(default)s)",
    )
    parser.set_defaults(run=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    import time

    if args.address and args.backend != "dask":
        raise InputError("--address needs --backend dask")
    spec = load(args.file)
    output = args.output or Path("results") / "sweeps" / args.file.stem
    started = time.perf_counter()
    done = run(spec, output, backend=args.backend, address=args.address, workers=args.workers, max_tasks=args.max_tasks)
    print(
        f"sweep {spec.name}: {done.total} tasks, ran {done.ran}, skipped {done.skipped} already done, "
        f"{time.perf_counter() - started:.1f} s; results in {done.output}"
    )
    return 0
