"""Measurement logs as CSV: the format written by ``fastarm simulate`` and read by
``fastarm estimate``.

Columns: ``t`` (s, strictly increasing), the model's measurement columns (five-bar:
``q_l1, q_l2, dq_l1, dq_l2``), optionally the input columns (``u1, u2``), then any other
columns (``true_*`` truth columns are carried along and ignored by estimators). An empty cell
is a missing value (NaN). Numbers are written with 17 significant digits, so a file
round-trips exactly.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..fivebar import INPUT_COLUMNS, MEASUREMENT_COLUMNS, TRUTH_COLUMNS, FiveBarSimulation
from .atomic import atomic_output

__all__ = ["Measurements", "read_measurements", "write_simulation"]


@dataclass(frozen=True)
class Measurements:
    """A measurement log: times, measurements (NaN = missing), inputs if present, extra columns."""

    t: np.ndarray
    z: np.ndarray
    u: np.ndarray | None
    extra: dict[str, np.ndarray]


def write_simulation(path: str | os.PathLike[str], simulation: FiveBarSimulation) -> None:
    """Write a simulation as one CSV: measurement columns, inputs, then the truth columns."""
    header = ("t", *MEASUREMENT_COLUMNS, *INPUT_COLUMNS, *TRUTH_COLUMNS)
    table = np.column_stack([simulation.t, simulation.measurements, simulation.inputs, simulation.truth])
    write_table(path, header, table)


def write_table(path: str | os.PathLike[str], header, table: np.ndarray) -> None:
    """Write a numeric table as CSV (NaN as an empty cell), atomically."""
    with atomic_output(path) as stream:
        stream.write(",".join(header) + "\n")
        for row in table:
            stream.write(",".join("" if math.isnan(v) else repr(float(v)) for v in row) + "\n")


def read_measurements(
    path: str | os.PathLike[str],
    measurement_columns=MEASUREMENT_COLUMNS,
    input_columns=INPUT_COLUMNS,
) -> Measurements:
    """Read and validate a measurement CSV.

    Raises :class:`fastarm.DataError` naming the file, the line and the column for: a missing
    file, an empty file, missing columns, a row of the wrong length, a cell that is not a
    number, an infinite value, a missing or non-finite time, and a time not greater than the
    previous one.
    """
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as stream:
            rows = list(csv.reader(stream))
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise DataError(f"{path}: cannot read ({error})") from None
    required = ("t", *measurement_columns)
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise DataError(f"{path}: empty file; expected a header line with the columns {','.join(required)}")
    header = [cell.strip() for cell in rows[0]]
    missing = [name for name in required if name not in header]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)} (found: {','.join(header)})")
    duplicated = sorted({name for name in header if header.count(name) > 1})
    if duplicated:
        raise DataError(f"{path}: duplicated column(s) {', '.join(duplicated)}")
    body = [(line, row) for line, row in enumerate(rows[1:], start=2) if any(cell.strip() for cell in row)]
    if not body:
        raise DataError(f"{path}: no data rows after the header")
    table = np.empty((len(body), len(header)))
    for i, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise DataError(f"{path}, line {line}: {len(row)} cells, the header has {len(header)}")
        for j, cell in enumerate(row):
            table[i, j] = _number(cell, path, line, header[j])
    column = {name: table[:, header.index(name)] for name in header}
    _check_time(column["t"], path, [line for line, _ in body])
    has_inputs = bool(input_columns) and all(name in header for name in input_columns)
    used = {"t", *measurement_columns, *(input_columns if has_inputs else ())}
    return Measurements(
        t=column["t"].copy(),
        z=np.column_stack([column[name] for name in measurement_columns]),
        u=np.column_stack([column[name] for name in input_columns]) if has_inputs else None,
        extra={name: values for name, values in column.items() if name not in used},
    )


def _number(cell: str, path: Path, line: int, name: str) -> float:
    text = cell.strip()
    if not text:
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise DataError(f"{path}, line {line}, column '{name}': {text!r} is not a number") from None
    if math.isinf(value):
        raise DataError(f"{path}, line {line}, column '{name}': {text!r} is infinite")
    if math.isnan(value):
        return math.nan
    return value


def _check_time(t: np.ndarray, path: Path, lines: list[int]) -> None:
    for i, value in enumerate(t):
        if not math.isfinite(value):
            raise DataError(f"{path}, line {lines[i]}, column 't': the time must be a finite number, found empty or NaN")
        if i and value <= t[i - 1]:
            raise DataError(
                f"{path}, line {lines[i]}, column 't': time {float(value)!r} is not greater than the previous "
                f"{float(t[i - 1])!r}"
            )
