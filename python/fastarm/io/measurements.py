"""Measurement logs as CSV: the format written by ``fastarm simulate`` and read by
``fastarm estimate``; and the validation every log reader ends in.

Columns: ``t`` (s, strictly increasing), the model's measurement columns (five-bar:
``q_l1, q_l2, dq_l1, dq_l2``), optionally the input columns (``u1, u2``), then any other
columns (``true_*`` truth columns are carried along and ignored by estimators). An empty cell
is a missing value (NaN). Numbers are written with 17 significant digits, so a file
round-trips exactly.

Every reader (CSV here, Parquet in :mod:`fastarm.io.parquet`, ROS 2 bags in
:mod:`fastarm.io.rosbag`) turns its file into named float columns and ends in
:func:`from_columns`, so the same rules hold for every format.
"""

from __future__ import annotations

import array
import csv
import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..fivebar import INPUT_COLUMNS, MEASUREMENT_COLUMNS, OPTIONAL_COLUMNS, TRUTH_COLUMNS, FiveBarSimulation
from .atomic import atomic_output

__all__ = [
    "iter_measurements",
    "Measurements",
    "check_columns",
    "from_columns",
    "read_measurements",
    "required_columns",
    "write_simulation",
    "write_table",
]


@dataclass(frozen=True)
class Measurements:
    """A measurement log.

    Attributes
    ----------
    t: (n,) sample times in s, finite and strictly increasing.
    z: (n, m) measurements in the order of the reader's ``measurement_columns``; NaN = missing.
    u: (n, k) inputs in the order of ``input_columns``, or None when the log has none.
    extra: every other column of the file by name, (n,) each (truth columns, for instance).
    reordered: number of samples the reader moved to put the times in order; only ROS 2 bags
        are sorted (by header stamp), CSV and Parquet logs must already be in order (0).
    """

    t: np.ndarray
    z: np.ndarray
    u: np.ndarray | None
    extra: dict[str, np.ndarray]
    reordered: int = 0


Place = Callable[[int, str], str]
"""``place(row, column)`` names a cell for an error message, e.g. ``"run.csv, line 3, column 'q_l2'"``."""


def check_columns(source: str, names: Sequence[str], required: Sequence[str]) -> None:
    """Check a log's column names before its data are read.

    Parameters
    ----------
    source: the file, as it is to appear in error messages.
    names: the column names found, in file order.
    required: the names that must be present.

    Raises :class:`fastarm.DataError` naming the missing or the duplicated columns.
    """
    missing = [name for name in required if name not in names]
    if missing:
        raise DataError(f"{source}: missing column(s) {', '.join(missing)} (found: {','.join(names)})")
    duplicated = sorted({name for name in names if list(names).count(name) > 1})
    if duplicated:
        raise DataError(f"{source}: duplicated column(s) {', '.join(duplicated)}")


def required_columns(measurement_columns: Sequence[str], optional_columns: Sequence[str]) -> tuple[str, ...]:
    """``t`` and the measurement columns a log must have: all but the optional ones."""
    return ("t", *(name for name in measurement_columns if name not in optional_columns))


def from_columns(
    source: str,
    columns: Mapping[str, np.ndarray],
    place: Place,
    measurement_columns: Sequence[str] = MEASUREMENT_COLUMNS,
    input_columns: Sequence[str] = INPUT_COLUMNS,
    reordered: int = 0,
    optional_columns: Sequence[str] = OPTIONAL_COLUMNS,
) -> Measurements:
    """Validate named float columns and pack them as :class:`Measurements`.

    Parameters
    ----------
    source: the file, as it is to appear in error messages.
    columns: (n,) float arrays by column name, in file order; NaN is a missing value.
    place: names a cell in error messages, ``place(row, column)`` with the 0-based row.
    measurement_columns: the columns of ``z``, in order; required, but for ``optional_columns``.
    input_columns: the columns of ``u``, in order; ``u`` is None unless all are present.
    reordered: passed on to :attr:`Measurements.reordered`.
    optional_columns: measurement columns that may be absent; then all missing (NaN).

    Raises :class:`fastarm.DataError` for: a missing required column, no rows, an infinite
    value in any column, and a time that is missing, NaN or not greater than the previous one.
    The first offending cell in row order is named.
    """
    names = list(columns)
    check_columns(source, names, required_columns(measurement_columns, optional_columns))
    n = len(columns["t"])
    if n == 0:
        raise DataError(f"{source}: no data rows")
    infinite = [
        (int(rows[0]), j) for j, name in enumerate(names) if (rows := np.flatnonzero(np.isinf(columns[name]))).size
    ]
    if infinite:
        row, j = min(infinite)
        value = float(columns[names[j]][row])
        raise DataError(f"{place(row, names[j])}: {str(value)!r} is infinite")
    t = np.asarray(columns["t"], dtype=np.float64)
    not_finite = np.flatnonzero(~np.isfinite(t))
    not_increasing = np.flatnonzero(t[1:] <= t[:-1]) + 1
    first_not_finite = int(not_finite[0]) if not_finite.size else n
    first_not_increasing = int(not_increasing[0]) if not_increasing.size else n
    if first_not_finite < min(first_not_increasing, n):
        raise DataError(f"{place(first_not_finite, 't')}: the time must be a finite number, found empty or NaN")
    if first_not_increasing < n:
        i = first_not_increasing
        raise DataError(f"{place(i, 't')}: time {float(t[i])!r} is not greater than the previous {float(t[i - 1])!r}")
    has_inputs = bool(input_columns) and all(name in columns for name in input_columns)
    used = {"t", *measurement_columns, *(input_columns if has_inputs else ())}
    return Measurements(
        t=np.array(t),
        z=np.column_stack(
            [
                np.asarray(columns[name], dtype=np.float64) if name in columns else np.full(n, np.nan)
                for name in measurement_columns
            ]
        ),
        u=np.column_stack([np.asarray(columns[name], dtype=np.float64) for name in input_columns])
        if has_inputs
        else None,
        extra={name: np.asarray(values, dtype=np.float64) for name, values in columns.items() if name not in used},
        reordered=reordered,
    )


def write_simulation(path: str | os.PathLike[str], simulation: FiveBarSimulation) -> None:
    """Write a simulation as one CSV: measurement columns, inputs, then the truth columns."""
    header = ("t", *MEASUREMENT_COLUMNS, *INPUT_COLUMNS, *TRUTH_COLUMNS)
    table = np.column_stack([simulation.t, simulation.measurements, simulation.inputs, simulation.truth])
    write_table(path, header, table)


def write_table(path: str | os.PathLike[str], header: Sequence[str], table: np.ndarray) -> None:
    """Write a numeric table as CSV (NaN as an empty cell, 17 significant digits), atomically.

    Parameters
    ----------
    path: the CSV file to write; replaced only once it is complete.
    header: the column names, one per column of ``table``.
    table: (n, len(header)) numbers.
    """
    with atomic_output(path) as stream:
        stream.write(",".join(header) + "\n")
        write_rows(stream, table)


def write_rows(stream, table: np.ndarray) -> None:
    """Append the rows of ``table`` to a CSV ``stream`` as :func:`write_table` writes them."""
    for row in table:
        stream.write(",".join("" if math.isnan(v) else repr(float(v)) for v in row) + "\n")


def read_measurements(
    path: str | os.PathLike[str],
    measurement_columns: Sequence[str] = MEASUREMENT_COLUMNS,
    input_columns: Sequence[str] = INPUT_COLUMNS,
    optional_columns: Sequence[str] = OPTIONAL_COLUMNS,
) -> Measurements:
    """Read and validate a measurement CSV, row by row (only the numbers are kept in memory).

    Parameters
    ----------
    path: the CSV file.
    measurement_columns: the columns of ``z``, in order; required, but for ``optional_columns``.
    input_columns: the columns of ``u``, in order; ``u`` is None unless all are present.
    optional_columns: measurement columns that may be absent (then missing, NaN).

    Raises :class:`fastarm.DataError` naming the file, the line and the column for: a missing
    file, an empty file, missing or duplicated columns, a row of the wrong length, a cell that
    is not a number, an infinite value, a missing or non-finite time, and a time not greater
    than the previous one.
    """
    path = Path(path)
    [batch] = _csv_batches(path, None, measurement_columns, input_columns, optional_columns)
    return batch


def iter_measurements(
    path: str | os.PathLike[str],
    batch_rows: int,
    measurement_columns: Sequence[str] = MEASUREMENT_COLUMNS,
    input_columns: Sequence[str] = INPUT_COLUMNS,
    optional_columns: Sequence[str] = OPTIONAL_COLUMNS,
) -> Iterator[Measurements]:
    """The log of :func:`read_measurements` as consecutive validated batches of ``batch_rows``
    rows, for logs too long to hold: the same errors, naming the line; a time not greater than
    the last one of the previous batch is one too."""
    return _csv_batches(Path(path), batch_rows, measurement_columns, input_columns, optional_columns)


def _csv_batches(
    path: Path,
    batch_rows: int | None,
    measurement_columns: Sequence[str],
    input_columns: Sequence[str],
    optional_columns: Sequence[str],
) -> Iterator[Measurements]:
    """Batches of ``batch_rows`` data rows (None: one batch of them all)."""
    try:
        with path.open(newline="", encoding="utf-8") as stream:
            rows = csv.reader(stream)
            header = [cell.strip() for cell in next(rows, [])]
            required = required_columns(measurement_columns, optional_columns)
            if not any(header):
                raise DataError(f"{path}: empty file; expected a header line with the columns {','.join(required)}")
            check_columns(str(path), header, required)
            values, lines = array.array("d"), array.array("q")
            previous = None
            for line, row in enumerate(rows, start=2):
                if not any(cell.strip() for cell in row):
                    continue
                if len(row) != len(header):
                    raise DataError(f"{path}, line {line}: {len(row)} cells, the header has {len(header)}")
                values.extend(_number(cell, path, line, name) for cell, name in zip(row, header, strict=True))
                lines.append(line)
                if batch_rows is not None and len(lines) == batch_rows:
                    batch = _csv_batch(
                        path, header, values, lines, previous, measurement_columns, input_columns, optional_columns
                    )
                    previous = float(batch.t[-1])
                    yield batch
                    values, lines = array.array("d"), array.array("q")
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise DataError(f"{path}: cannot read ({error})") from None
    if lines:
        yield _csv_batch(path, header, values, lines, previous, measurement_columns, input_columns, optional_columns)
    elif previous is None:
        raise DataError(f"{path}: no data rows after the header")


def _csv_batch(path, header, values, lines, previous, measurement_columns, input_columns, optional_columns):
    table = np.frombuffer(values, dtype=np.float64).reshape(len(lines), len(header))
    columns = {name: table[:, j] for j, name in enumerate(header)}
    t0 = columns["t"][0]
    if previous is not None and np.isfinite(t0) and not t0 > previous:
        raise DataError(
            f"{path}, line {lines[0]}, column 't': time {float(t0)!r} is not greater than the previous {previous!r}"
        )
    return from_columns(
        str(path),
        columns,
        lambda row, name: f"{path}, line {lines[row]}, column '{name}'",
        measurement_columns,
        input_columns,
        optional_columns=optional_columns,
    )


def _number(cell: str, path: Path, line: int, name: str) -> float:
    text = cell.strip()
    if not text:
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise DataError(f"{path}, line {line}, column '{name}': {text!r} is not a number") from None
