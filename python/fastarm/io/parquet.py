"""Measurement logs as Parquet files (pyarrow): the same columns and rules as the CSV format
of :mod:`fastarm.io.measurements`.

A column may be of any floating-point or integer type (read as float64); a null or a NaN is
a missing value. Files are read one batch of rows at a time (without pre-buffering whole row
groups) into preallocated float64 arrays: the peak memory is about twice the numbers (the
columns read and the packed ``t, z, u``). Files are written in row groups of
:data:`BATCH_ROWS` rows. pyarrow is imported on first use. Errors name the file, the 0-based
row index and the column.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..fivebar import INPUT_COLUMNS, MEASUREMENT_COLUMNS, OPTIONAL_COLUMNS
from .atomic import atomic_output
from .measurements import Measurements, check_columns, from_columns, required_columns

__all__ = ["iter_parquet", "read_parquet", "write_parquet", "ParquetTableWriter"]

BATCH_ROWS = 65536
"""Rows converted per batch while reading, and rows per row group when writing."""


def read_parquet(
    path: str | os.PathLike[str],
    measurement_columns: Sequence[str] = MEASUREMENT_COLUMNS,
    input_columns: Sequence[str] = INPUT_COLUMNS,
    optional_columns: Sequence[str] = OPTIONAL_COLUMNS,
) -> Measurements:
    """Read and validate a measurement log stored as Parquet.

    Parameters
    ----------
    path: the Parquet file.
    measurement_columns: the columns of ``z``, in order; required, but for ``optional_columns``.
    input_columns: the columns of ``u``, in order; ``u`` is None unless all are present.
    optional_columns: measurement columns that may be absent (then missing, NaN).

    Raises :class:`fastarm.DataError` naming the file (and the row index and column where
    there is one) for: a missing file, a file that is not Parquet or is truncated, missing or
    duplicated columns, a column that is not numeric, no rows, an infinite value, a missing
    or non-finite time, and a time not greater than the previous one.
    """
    file = _open(path, measurement_columns, optional_columns)
    n = file.metadata.num_rows
    columns = {name: np.empty(n) for name in file.schema_arrow.names}
    for start, batch in _batches(file, path, BATCH_ROWS):
        for name, values in batch.items():
            columns[name][start : start + values.size] = values
    return from_columns(
        str(path),
        columns,
        lambda row, name: f"{path}, row index {row}, column '{name}'",
        measurement_columns,
        input_columns,
        optional_columns=optional_columns,
    )


def iter_parquet(
    path: str | os.PathLike[str],
    batch_rows: int = BATCH_ROWS,
    measurement_columns: Sequence[str] = MEASUREMENT_COLUMNS,
    input_columns: Sequence[str] = INPUT_COLUMNS,
    optional_columns: Sequence[str] = OPTIONAL_COLUMNS,
) -> Iterator[Measurements]:
    """The log of :func:`read_parquet` as consecutive validated batches of ``batch_rows`` rows
    (the last one shorter), for logs too long to hold: memory stays about twice one batch. The
    same errors, naming the row index in the whole file; a time not greater than the last one
    of the previous batch is one too."""
    file = _open(path, measurement_columns, optional_columns)
    if file.metadata.num_rows == 0:
        raise DataError(f"{path}: no data rows")
    previous = None
    for start, columns in _batches(file, path, batch_rows):
        t = columns["t"]
        if previous is not None and np.isfinite(t[0]) and not t[0] > previous:
            raise DataError(
                f"{path}, row index {start}, column 't': time {float(t[0])!r} is not greater than the previous "
                f"{previous!r}"
            )
        batch = from_columns(
            str(path),
            columns,
            functools.partial(_place, path, start),
            measurement_columns,
            input_columns,
            optional_columns=optional_columns,
        )
        previous = float(batch.t[-1])
        yield batch


def _place(path, start: int, row: int, name: str) -> str:
    return f"{path}, row index {start + row}, column '{name}'"


def _open(path: str | os.PathLike[str], measurement_columns: Sequence[str], optional_columns: Sequence[str]):
    """The Parquet file at ``path``, its columns checked."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such file")
    try:
        file = pq.ParquetFile(path, pre_buffer=False)
    except (pa.ArrowException, OSError) as error:
        raise DataError(
            f"{path}: not a readable Parquet file, it is truncated or corrupt ({_one_line(error)})"
        ) from None
    schema = file.schema_arrow
    check_columns(str(path), schema.names, required_columns(measurement_columns, optional_columns))
    for field in schema:
        if not (pa.types.is_floating(field.type) or pa.types.is_integer(field.type) or pa.types.is_null(field.type)):
            raise DataError(f"{path}, column '{field.name}': type {field.type} is not a number type")
    return file


def _batches(file, path, batch_rows: int) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """``(first row index, float64 columns by name)`` per batch, checked against the file's
    metadata (a truncated or corrupt file is an error)."""
    import pyarrow as pa

    n = file.metadata.num_rows
    names = file.schema_arrow.names
    start = 0
    try:
        for batch in file.iter_batches(batch_size=batch_rows):
            stop = start + batch.num_rows
            if stop > n:
                raise DataError(f"{path}: more rows than the file's metadata says ({n}); the file is corrupt")
            columns = {
                name: _floats(values, Path(path), name) for name, values in zip(names, batch.columns, strict=True)
            }
            yield start, columns
            start = stop
    except (pa.ArrowException, OSError) as error:
        raise DataError(
            f"{path}: cannot read row index {start} on, the file is truncated or corrupt ({_one_line(error)})"
        ) from None
    if start != n:
        raise DataError(f"{path}: {start} rows read, the file's metadata says {n}; the file is truncated or corrupt")


def write_parquet(path: str | os.PathLike[str], header: Sequence[str], table: np.ndarray) -> None:
    """Write a numeric table as a Parquet file of float64 columns (NaN kept as NaN), atomically.

    Parameters
    ----------
    path: the Parquet file to write; replaced only once it is complete.
    header: the column names, one per column of ``table``.
    table: (n, len(header)) numbers.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = np.asarray(table, dtype=np.float64)
    arrays = [pa.array(np.ascontiguousarray(table[:, j])) for j in range(table.shape[1])]
    with atomic_output(path, "wb") as stream:
        pq.write_table(pa.table(arrays, names=list(header)), stream, row_group_size=BATCH_ROWS)


class ParquetTableWriter:
    """Writes a numeric table as Parquet into ``stream`` in consecutive blocks of rows (float64
    columns, row groups of :data:`BATCH_ROWS` rows), for output too long to hold; open the
    stream with :func:`~fastarm.io.atomic.atomic_output` so that a failed run leaves nothing."""

    def __init__(self, stream, header: Sequence[str]):
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._header = list(header)
        self._writer = pq.ParquetWriter(stream, pa.schema([(name, pa.float64()) for name in header]))

    def write(self, table: np.ndarray) -> None:
        """Append the rows of ``table`` ((n, len(header)) numbers)."""
        import pyarrow as pa

        arrays = [pa.array(np.ascontiguousarray(table[:, j], dtype=np.float64)) for j in range(table.shape[1])]
        self._writer.write_table(pa.table(arrays, names=self._header), row_group_size=BATCH_ROWS)

    def close(self) -> None:
        """Write the file's footer (the stream stays open)."""
        self._writer.close()


def _floats(values, path: Path, name: str) -> np.ndarray:
    import pyarrow as pa

    try:
        floats = values.cast(pa.float64())
    except pa.ArrowInvalid as error:
        raise DataError(f"{path}, column '{name}': cannot convert to float64 ({_one_line(error)})") from None
    return floats.fill_null(np.nan).to_numpy(zero_copy_only=False)


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())
