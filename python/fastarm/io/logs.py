"""One entry point for measurement logs of every format, and output by file extension.

Inputs: CSV (``.csv``, :mod:`fastarm.io.measurements`), Parquet (``.parquet``,
:mod:`fastarm.io.parquet`) and ROS 2 bags (a bag folder, or one ``.db3`` or ``.mcap``
storage file, :mod:`fastarm.io.rosbag`). Outputs: CSV or Parquet. The same data give the
same :class:`~fastarm.io.measurements.Measurements` in every format.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import DataError, InputError
from .measurements import Measurements, read_measurements, write_table
from .parquet import read_parquet, write_parquet
from .rosbag import DEFAULT_TOPIC, STORAGE_SUFFIXES, read_joint_states

__all__ = ["OUTPUT_SUFFIXES", "log_format", "output_format", "read_log", "write_log"]

OUTPUT_SUFFIXES = (".csv", ".parquet")


def log_format(path: str | os.PathLike[str]) -> str:
    """The format of a log: ``"csv"``, ``"parquet"`` or ``"bag"``, from the path alone.

    Parameters
    ----------
    path: a ``.csv`` or ``.parquet`` file, a bag folder, or a ``.db3`` or ``.mcap`` file.

    Raises :class:`fastarm.DataError` for a path without a known suffix that is not a
    folder, saying which formats are supported.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if path.is_dir() or suffix in STORAGE_SUFFIXES:
        return "bag"
    if suffix in OUTPUT_SUFFIXES:
        return suffix[1:]
    if not path.exists():
        raise DataError(f"{path}: no such file or folder")
    raise DataError(
        f"{path}: unknown log format '{suffix}'; supported: .csv, .parquet, a ROS 2 bag folder, "
        f"{', '.join(STORAGE_SUFFIXES)}"
    )


def read_log(
    path: str | os.PathLike[str],
    *,
    topic: str | None = None,
    joints: Sequence[str] | None = None,
    motor_joints: Sequence[str] | None = None,
) -> Measurements:
    """Read and validate a five-bar measurement log of any supported format.

    Parameters
    ----------
    path: a CSV file (``.csv``), a Parquet file (``.parquet``), or a ROS 2 bag: its folder or
        one storage file (``.db3``, ``.mcap``). See :func:`log_format`.
    topic: bags only: the ``sensor_msgs/msg/JointState`` topic; default ``/joint_states``.
    joints: bags only: the bag's names of the joints of link 1 and link 2, in this order;
        required for a bag (the error lists the names found).
    motor_joints: bags only: the bag's names of the motors of joints 1 and 2, if it has them
        (their positions are the motor encoders, their efforts the torques).

    Returns :class:`~fastarm.io.measurements.Measurements`: ``t``, ``z`` (``q_l1, q_l2,
    dq_l1, dq_l2``), ``u`` (``u1, u2``) or None, the other columns, and for a bag the
    number of messages it had to reorder.

    Raises :class:`fastarm.DataError` naming the file and the place of the problem, and
    :class:`fastarm.InputError` for ``topic`` or ``joints`` given for a CSV or Parquet file.
    """
    path = Path(path)
    kind = log_format(path)
    if kind == "bag":
        return read_joint_states(path, joints, DEFAULT_TOPIC if topic is None else topic, motor_joints=motor_joints)
    if topic is not None or joints is not None or motor_joints is not None:
        raise InputError(
            f"{path}: topic and joints (--topic, --joints, --motor-joints) apply to ROS 2 bags only, this is a "
            f"{kind} file"
        )
    return read_parquet(path) if kind == "parquet" else read_measurements(path)


def log_columns(path: str | os.PathLike[str]) -> tuple[str, ...]:
    """The column names of a CSV or Parquet log without reading its rows; () for a bag or a file
    that cannot be read (its reader then says what is wrong)."""
    try:
        kind = log_format(path)
        if kind == "parquet":
            import pyarrow.parquet as pq

            return tuple(pq.read_schema(path).names)
        if kind == "csv":
            with Path(path).open(newline="", encoding="utf-8") as stream:
                return tuple(cell.strip() for cell in next(csv.reader(stream), []))
    except Exception:  # noqa: BLE001 - the reader reports the file's problem
        return ()
    return ()


def output_format(path: str | os.PathLike[str]) -> str:
    """The output format by the file's extension: ``"csv"`` or ``"parquet"``.

    Raises :class:`fastarm.DataError` for another extension, listing the supported ones.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in OUTPUT_SUFFIXES:
        raise DataError(f"{path}: unknown output format '{suffix}'; supported: {', '.join(OUTPUT_SUFFIXES)}")
    return suffix[1:]


def write_log(path: str | os.PathLike[str], header: Sequence[str], table: np.ndarray) -> None:
    """Write a numeric table as CSV or Parquet by the extension of ``path``, atomically.

    Parameters
    ----------
    path: the ``.csv`` or ``.parquet`` file to write.
    header: the column names, one per column of ``table``.
    table: (n, len(header)) numbers; NaN is written as an empty CSV cell or a Parquet NaN.
    """
    if output_format(path) == "parquet":
        write_parquet(path, header, table)
    else:
        write_table(path, header, table)
