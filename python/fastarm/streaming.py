"""Estimation from file to file in batches: a log of any length in constant memory.

The rows go through one estimator of the core (:class:`fastarm._core.OnlineEstimator`) batch
after batch, so the estimates are those of :func:`fastarm.estimate` on the whole log, bit for
bit; each batch's estimates are written before the next batch is read. Parquet and CSV logs are
read batch by batch (:func:`fastarm.io.parquet.iter_parquet`,
:func:`fastarm.io.measurements.iter_measurements`); a bag is read whole (its messages must be
put in time order) and then run in batches (its output still streams). The output is written to a temporary file and
renamed when complete. See docs/estimation.md, "Long logs".
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from . import fivebar
from .errors import InputError
from .estimation import STUCK_AFTER, check_rows, online
from .io.atomic import atomic_output
from .io.logs import log_format, output_format, read_log
from .io.measurements import Measurements, iter_measurements, write_rows
from .io.parquet import BATCH_ROWS, ParquetTableWriter, iter_parquet

__all__ = ["BATCH_ROWS", "OUTPUT_COLUMNS", "estimate_file"]

OUTPUT_COLUMNS = ("t", *(c for name in fivebar.QUANTITIES for c in (name, f"{name}_std")), "nis")
"""The columns ``fastarm estimate`` writes."""
ENCODER_CHANNELS = ("q_l1", "q_l2", *fivebar.MOTOR_COLUMNS, "dq_l1", "dq_l2")


def estimate_file(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    model: str = "fivebar",
    filter: str = "ukf",
    formulation: str | None = None,
    *,
    batch_rows: int = BATCH_ROWS,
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
    :data:`OUTPUT_COLUMNS`), ``batch_rows`` rows at a time.

    Parameters
    ----------
    source: a Parquet, CSV or bag log, as :func:`fastarm.io.read_log` reads it (``topic``,
        ``joints``, ``motor_joints`` for a bag).
    formulation: default ``encoders`` when the log has the motor encoder columns, else
        ``consistent``.
    batch_rows: rows per batch; the memory is that of one batch, whatever the log's length.
    the others: as for :func:`fastarm.estimate`.

    Returns ``rows``, ``formulation``, the final ``diagnostics``, ``stuck_episodes`` (channel,
    start, end or None) and ``reordered`` (bag messages put in order).
    """
    if not (isinstance(batch_rows, int) and batch_rows >= 1):
        raise InputError(f"batch_rows = {batch_rows!r}: must be a positive integer")
    kind = output_format(output)
    batches, reordered = _batches(Path(source), batch_rows, topic, joints, motor_joints)
    first = next(batches)
    formulation, channels = _formulation(formulation, first)
    engine, _, _ = online(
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
    rows, diagnostics = 0, {}
    with atomic_output(output, "wb" if kind == "parquet" else "w") as stream:
        writer = ParquetTableWriter(stream, OUTPUT_COLUMNS) if kind == "parquet" else None
        if writer is None:
            stream.write(",".join(OUTPUT_COLUMNS) + "\n")
        for batch in _chain(first, batches):
            t, z, u = check_rows(formulation, batch.t, _measurements(formulation, batch), batch.u)
            out = engine.run(t, z, u)
            columns = [t]
            for i in range(len(fivebar.QUANTITIES)):
                columns += [out["outputs"][:, i], out["outputs_std"][:, i]]
            table = np.column_stack([*columns, out["nis"]])
            if writer is None:
                write_rows(stream, table)
            else:
                writer.write(table)
            episodes.add(t, out["stuck"])
            rows += t.size
            diagnostics = out["diagnostics"]
        if writer is not None:
            writer.close()
    return {
        "rows": rows,
        "formulation": formulation,
        "diagnostics": diagnostics,
        "stuck_episodes": episodes.finish(),
        "reordered": reordered,
    }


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


def _formulation(formulation: str | None, first: Measurements) -> tuple[str, tuple[str, ...]]:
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
