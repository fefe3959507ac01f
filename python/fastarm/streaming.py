"""Estimation from file to file in batches: a log of any length in constant memory.

The rows go through one estimator of the core (:class:`fastarm._core.OnlineEstimator`) batch
after batch, so the estimates are those of :func:`fastarm.estimate` on the whole log, bit for
bit; each batch's estimates are written before the next batch is read. Parquet and CSV logs are
read batch by batch (:func:`fastarm.io.parquet.iter_parquet`,
:func:`fastarm.io.measurements.iter_measurements`); a bag is read whole (its messages must be
put in time order) and then run in batches (its output still streams). With ``smooth``, the
forward pass goes to temporary files and the smoother runs back over them segment by segment
(:class:`_Smoother`). The output is written to a temporary file and renamed when complete. See
docs/estimation.md, "Long logs".
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from . import fivebar
from .errors import DataError, InputError
from .estimation import STUCK_AFTER, Target, check_rows, log_measurement_noise, online, target
from .io.atomic import atomic_output, check_folder
from .io.logs import log_columns, log_format, output_format, read_log
from .io.measurements import Measurements, iter_measurements, write_rows
from .io.parquet import BATCH_ROWS, ParquetTableWriter, iter_parquet
from .robot import Robot

__all__ = ["BATCH_ROWS", "OUTPUT_COLUMNS", "estimate_file"]


def output_columns(names: Iterable[str]) -> tuple[str, ...]:
    """The columns an estimate writes: ``t``, each estimate and its ``<name>_std``, ``nis``."""
    return ("t", *(c for name in names for c in (name, f"{name}_std")), "nis")


OUTPUT_COLUMNS = output_columns(fivebar.QUANTITIES)
"""The columns ``fastarm estimate`` writes for the five-bar."""
SEGMENT_ROWS = 8192
"""Rows the smoother records and smooths at a time (the core holds about 5 kB per row of a
segment while it does: its forward rows, unpacked and packed, and the smoothed estimates)."""
ENCODER_CHANNELS = ("q_l1", "q_l2", *fivebar.MOTOR_COLUMNS, "dq_l1", "dq_l2")


def estimate_file(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    model: str | Robot = "fivebar",
    filter: str = "ukf",
    formulation: str | None = None,
    *,
    batch_rows: int = BATCH_ROWS,
    smooth: bool = False,
    topic: str | None = None,
    joints=None,
    motor_joints=None,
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
) -> dict[str, Any]:
    """Estimate from the log ``source`` into ``output`` (``.csv`` or ``.parquet``, the columns of
    :data:`OUTPUT_COLUMNS`, or an arm's :func:`output_columns`), ``batch_rows`` rows at a time.

    Parameters
    ----------
    source: a Parquet, CSV or bag log, as :func:`fastarm.io.read_log` reads it (``topic``,
        ``joints``, ``motor_joints`` for a bag); for an arm (``model`` a
        :class:`~fastarm.robot.Robot`), a CSV or Parquet log with the columns of its
        :attr:`~fastarm.robot.Robot.measurement_names` it has (any may be absent, at least one
        present) and of its :attr:`~fastarm.robot.Robot.input_names` (all required).
    formulation: default ``encoders`` when the log has the motor encoder columns, else
        ``consistent``; an arm's kind for an arm.
    batch_rows: rows per batch; the memory is that of one batch, whatever the log's length.
    smooth: the Rauch-Tung-Striebel smoother back over the whole log, as
        ``fastarm.estimate(..., smooth=True)`` (the same numbers): the forward pass is kept in
        temporary files next to ``output`` (see :class:`_Smoother` for their size per row), the
        memory still that of a few batches.
    the others: as for :func:`fastarm.estimate`.

    Returns ``rows``, ``formulation``, the final ``diagnostics``, ``stuck_episodes`` (channel,
    start, end or None) and ``reordered`` (bag messages put in order).
    """
    if not (isinstance(batch_rows, int) and batch_rows >= 1):
        raise InputError(f"batch_rows = {batch_rows!r}: must be a positive integer")
    kind = output_format(output)
    folder = check_folder(output)
    if isinstance(model, Robot):
        batches, reordered = arm_batches(Path(source), batch_rows, model, topic, joints, motor_joints)
    else:
        batches, reordered = _batches(Path(source), batch_rows, topic, joints, motor_joints)
    first = next(batches)
    formulation, channels = _formulation(model, formulation, first)
    goal = target(model, formulation)
    if R is None:
        # The first batch's readings set an arm's R (as fastarm.estimate's whole log does).
        R = log_measurement_noise(goal, first.z)
    engine, _, _, _ = online(
        model,
        filter,
        formulation,
        None,
        None,
        None,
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
    episodes = _Episodes(channels)
    forward = _Forward(engine, goal, episodes, record=smooth)
    passes = forward.run(_chain(first, batches))
    if smooth:
        with _scratch_folder(output, folder) as scratch:
            smoother = _Smoother(engine, Path(scratch), batch_rows)
            smoother.store(passes)
            smoother.backward()
            _write(output, kind, output_columns(goal.outputs), smoother.tables())
        output_repairs = smoother.output_repairs
    else:
        _write(output, kind, output_columns(goal.outputs), (table for table, _ in passes))
        output_repairs = forward.output_repairs
    return {
        "rows": forward.rows,
        "formulation": formulation,
        "diagnostics": _with_output_repairs(forward.diagnostics, output_repairs),
        "stuck_episodes": episodes.finish(),
        "reordered": reordered,
    }


def _scratch_folder(output: str | os.PathLike[str], folder: Path) -> tempfile.TemporaryDirectory:
    """A temporary folder beside the output, for the smoother's forward pass: it is several times
    the log's size, and /tmp may be small."""
    try:
        return tempfile.TemporaryDirectory(prefix=".fastarm-smooth-", dir=folder)
    except OSError as error:
        raise DataError(
            f"{output}: cannot write the smoother's temporary files in '{folder}' ({error.strerror or error})"
        ) from None


def _write(output: str | os.PathLike[str], kind: str, columns: tuple[str, ...], tables: Iterable[np.ndarray]) -> None:
    """Writes the tables of ``columns``, in order, as one CSV or Parquet file (atomically)."""
    with atomic_output(output, "wb" if kind == "parquet" else "w") as stream:
        writer = ParquetTableWriter(stream, columns) if kind == "parquet" else None
        if writer is None:
            stream.write(",".join(columns) + "\n")
        for table in tables:
            if writer is None:
                write_rows(stream, table)
            else:
                writer.write(table)
        if writer is not None:
            writer.close()


def _output_table(t: np.ndarray, outputs: np.ndarray, std: np.ndarray, nis: np.ndarray) -> np.ndarray:
    """The rows of :func:`output_columns`: t, each output and its standard deviation, NIS."""
    table = np.empty((t.size, 2 * outputs.shape[1] + 2))
    table[:, 0], table[:, -1] = t, nis
    table[:, 1:-1:2], table[:, 2:-1:2] = outputs, std
    return table


Repairs = tuple[int, float]
"""A count of covariance repairs and the largest correction among them."""


def _with_output_repairs(diagnostics: dict[str, Any], outputs: Repairs) -> dict[str, Any]:
    """The filter's counters of the last batch with the output moments' repairs of the whole
    log (each batch's run counts only its own)."""
    total = dict(diagnostics)
    count, largest = outputs
    total["repairs"] += count - diagnostics["output_covariance_repairs"]
    total["output_covariance_repairs"], total["output_covariance_largest_correction"] = count, largest
    total["largest_correction"] = max(
        largest,
        diagnostics["state_covariance_largest_correction"],
        diagnostics["innovation_covariance_largest_correction"],
    )
    return total


def _added(repairs: Repairs, count: int, largest: float) -> Repairs:
    return repairs[0] + count, max(repairs[1], largest)


class _Forward:
    """The forward pass, batch by batch: each batch's output table as it is filtered with (when
    recording, for the smoother) its packed forward rows; the stuck episodes and counters."""

    def __init__(self, engine, goal: Target, episodes: _Episodes, *, record: bool):
        self.engine, self.goal, self.episodes, self.record = engine, goal, episodes, record
        self.rows = 0
        self.diagnostics: dict[str, Any] = {}
        self.output_repairs: Repairs = (0, 0.0)
        engine.record(record)

    def run(self, batches: Iterator[Measurements]) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
        for batch in batches:
            t, z, u = check_rows(self.goal, batch.t, _measurements(self.goal.formulation, batch), batch.u)
            # The recording of a whole batch would hold 1.7 kB per row: drain it every segment.
            step = SEGMENT_ROWS if self.record else t.size
            for start in range(0, t.size, step):
                part = slice(start, start + step)
                yield self._rows(t[part], z[part], u[part])

    def _rows(self, t: np.ndarray, z: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        out = self.engine.run(t, z, u)
        self.episodes.add(t, out["stuck"])
        self.rows += t.size
        d = self.diagnostics = out["diagnostics"]
        count, largest = d["output_covariance_repairs"], d["output_covariance_largest_correction"]
        self.output_repairs = _added(self.output_repairs, count, largest)
        packed = self.engine.drain_recorded() if self.record else None
        return _output_table(t, out["outputs"], out["outputs_std"], out["nis"]), packed


class _Smoother:
    """The Rauch-Tung-Striebel smoother over a forward pass kept in two temporary files: the
    packed forward rows (``forward.f64``: 8 (1 + n² + 3n + n² + p) bytes per row, 2.6 kB for the
    paper's 12 states and 1.2 kB for 8) and the output table (``table.f64``: 8 bytes per column,
    264 bytes per row). The backward pass runs segment by segment of :data:`SEGMENT_ROWS` rows from the
    log's end, overwriting the table's estimates, which are then read forward; memory is a few
    segments, whatever the log's length, and the numbers are those of the smoother in one piece."""

    def __init__(self, engine, scratch: Path, batch_rows: int):
        self.engine, self.batch_rows, self.segment_rows = engine, batch_rows, min(batch_rows, SEGMENT_ROWS)
        self.forward_path, self.table_path = scratch / "forward.f64", scratch / "table.f64"
        self.rows, self.width = 0, 0
        self.columns = len(OUTPUT_COLUMNS)
        self.output_repairs: Repairs = (0, 0.0)

    def store(self, passes: Iterator[tuple[np.ndarray, np.ndarray | None]]) -> None:
        """Writes the forward pass to the two files."""
        with open(self.forward_path, "wb") as forward, open(self.table_path, "wb") as table_file:
            for table, packed in passes:
                assert packed is not None and packed.shape[0] == table.shape[0]
                packed.tofile(forward)
                table.tofile(table_file)
                self.rows += table.shape[0]
                self.width = packed.shape[1]

    def backward(self) -> None:
        """Smooths the segments from the last to the first, each with the row after it."""
        after: tuple[np.ndarray, np.ndarray] | None = None
        with open(self.forward_path, "rb") as forward, open(self.table_path, "r+b") as table_file:
            for start in reversed(range(0, self.rows, self.segment_rows)):
                count = min(self.segment_rows, self.rows - start)
                packed = _read(forward, start, count, self.width)
                segment = self.engine.smooth_segment(packed, start, *(after or ()))
                table = _read(table_file, start, count, self.columns)
                table[:, 1:-1:2], table[:, 2:-1:2] = segment["outputs"], segment["outputs_std"]
                table_file.seek(start * self.columns * 8)
                table.tofile(table_file)
                after = packed[0], segment["first"]
                repairs = segment["output_covariance_repairs"], segment["output_covariance_largest_correction"]
                self.output_repairs = _added(self.output_repairs, *repairs)

    def tables(self) -> Iterator[np.ndarray]:
        """The smoothed output table, batch by batch from the first row."""
        with open(self.table_path, "rb") as table_file:
            for start in range(0, self.rows, self.batch_rows):
                yield _read(table_file, start, min(self.batch_rows, self.rows - start), self.columns)


def _read(file, start: int, rows: int, width: int) -> np.ndarray:
    file.seek(start * width * 8)
    return np.fromfile(file, dtype=np.float64, count=rows * width).reshape(rows, width)


def _batches(source: Path, batch_rows: int, topic, joints, motor_joints) -> tuple[Iterator[Measurements], int]:
    kind = log_format(source)
    if kind != "bag" and topic is None and joints is None and motor_joints is None:
        read = iter_parquet if kind == "parquet" else iter_measurements
        return read(source, batch_rows), 0
    whole = read_log(source, topic=topic, joints=joints, motor_joints=motor_joints)
    return _slices(whole, batch_rows), whole.reordered


def _slices(log: Measurements, batch_rows: int) -> Iterator[Measurements]:
    for start in range(0, log.t.size, batch_rows):
        part = slice(start, start + batch_rows)
        yield Measurements(
            t=log.t[part],
            z=log.z[part],
            u=None if log.u is None else log.u[part],
            extra={name: values[part] for name, values in log.extra.items()},
        )


def _chain(first: Measurements, rest: Iterator[Measurements]) -> Iterator[Measurements]:
    yield first
    yield from rest


def arm_batches(
    source: Path, batch_rows: int, robot: Robot, topic, joints, motor_joints
) -> tuple[Iterator[Measurements], int]:
    """An arm's log in batches (its measurement columns, any may be absent, and its torques)
    and the number of bag messages put in order; a bag's JointState topic by joint name
    (``joints``, default the robot's own names, and ``motor_joints`` for motor encoders)."""
    measured, inputs = robot.measurement_names, robot.input_names
    if log_format(source) == "bag":
        whole = _arm_bag(source, robot, topic, joints, motor_joints)
        return _slices(whole, batch_rows), whole.reordered
    if topic is not None or joints is not None or motor_joints is not None:
        raise InputError(f"{source}: topic and joints (--topic, --joints, --motor-joints) apply to ROS 2 bags only")
    columns = log_columns(source)
    if columns and not any(name in columns for name in measured):
        raise DataError(f"{source}: no measurement column of {robot.name}; expected some of {', '.join(measured)}")
    missing = [name for name in inputs if columns and name not in columns]
    if missing:
        raise DataError(f"{source}: missing the applied torque column(s) {', '.join(missing)}")
    read = iter_parquet if log_format(source) == "parquet" else iter_measurements
    return read(source, batch_rows, measured, inputs, measured), 0


def _arm_bag(source: Path, robot: Robot, topic, joints, motor_joints) -> Measurements:
    """A bag's JointState topic as an arm's log, ``z`` in the order of its measurements."""
    from .io.rosbag import DEFAULT_TOPIC, read_joint_states

    names = robot.joint_names
    if motor_joints is not None and not robot.elastic:
        raise InputError(f"{source}: motor joints are for an elastic arm (give --elasticity)")
    positions, velocities = [f"q_{j}" for j in names], [f"dq_{j}" for j in names]
    log = read_joint_states(
        source,
        names if joints is None else joints,
        DEFAULT_TOPIC if topic is None else topic,
        (*positions, *velocities),
        robot.input_names,
        motor_joints=motor_joints,
        motor_columns=[f"q_m_{j}" for j in names],
    )
    if log.u is None:
        raise DataError(f"{source}: the JointState messages carry no effort: the applied torques are needed")
    given = {name: log.z[:, k] for k, name in enumerate((*positions, *velocities))} | log.extra
    nan = np.full(log.t.size, np.nan)
    z = np.column_stack([given.get(name, nan) for name in robot.measurement_names])
    return Measurements(t=log.t, z=z, u=log.u, extra={}, reordered=log.reordered)


def _formulation(model, formulation: str | None, first: Measurements) -> tuple[str, tuple[str, ...]]:
    if isinstance(model, Robot):
        return target(model, formulation).formulation, tuple(model.measurement_names)
    motors = all(name in first.extra for name in fivebar.MOTOR_COLUMNS)
    formulation = formulation or ("encoders" if motors else "consistent")
    if formulation == "encoders" and not motors:
        raise InputError(f"--formulation encoders needs the motor encoder columns {', '.join(fivebar.MOTOR_COLUMNS)}")
    return formulation, ENCODER_CHANNELS if formulation == "encoders" else fivebar.MEASUREMENT_COLUMNS


def _measurements(formulation: str, batch: Measurements) -> np.ndarray:
    if formulation != "encoders":
        return batch.z
    return np.column_stack([batch.z[:, :2], *(batch.extra[name] for name in fivebar.MOTOR_COLUMNS), batch.z[:, 2:]])


class _Episodes:
    """Stuck episodes from the per-row stuck bits of consecutive batches."""

    def __init__(self, channels: tuple[str, ...]):
        self.channels = channels
        self.open: dict[int, float] = {}
        self.done: list[tuple[str, float, float | None]] = []

    def add(self, t: np.ndarray, bits: np.ndarray) -> None:
        for i, name in enumerate(self.channels):
            flags = (bits >> i) & 1 == 1
            was = i in self.open
            changes = np.flatnonzero(np.diff(np.concatenate([[was], flags]).astype(np.int8)))
            for row in changes:
                if flags[row]:
                    self.open[i] = float(t[row])
                else:
                    self.done.append((name, self.open.pop(i), float(t[row])))

    def finish(self) -> list[tuple[str, float, float | None]]:
        ended: list[tuple[str, float, float | None]] = [
            (self.channels[i], start, None) for i, start in self.open.items()
        ]
        return sorted(self.done + ended, key=lambda e: e[1])
