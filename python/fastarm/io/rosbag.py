"""Measurement logs from ROS 2 bags (the ``rosbags`` library; no ROS installation needed).

A bag is read from its folder (``metadata.yaml`` and the storage files, sqlite3 ``.db3`` or
MCAP ``.mcap``) or from one storage file. One topic of type ``sensor_msgs/msg/JointState``
gives the log: the named joints are the model's measured joints, in order; for each message

- ``t`` = ``header.stamp.sec + header.stamp.nanosec * 1e-9``;
- ``position`` of the joints → the position columns (five-bar ``q_l1, q_l2``);
- ``velocity`` → the velocity columns (``dq_l1, dq_l2``); an empty array is missing (NaN);
- ``effort`` → the inputs (``u1, u2``) if every message has it, else the log has no inputs;
- with motor joints named too, their ``position`` → the motor encoder columns (``q_m1, q_m2``),
  and the inputs are *their* efforts: a flexible joint's motor torque acts on the motor.

An empty position array is missing too (JointState's convention for "not measured").
Messages are streamed: only the needed numbers are kept (8 bytes each). They are sorted by
header stamp; :attr:`Measurements.reordered` counts the messages whose stamp is earlier than
that of a message before them in the bag. Then the rules of every log apply
(:func:`fastarm.io.measurements.from_columns`). Messages are counted from 0 in bag order, and
errors name the bag, the topic, the message and its stamp.
"""

from __future__ import annotations

import array
import functools
import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from ..errors import DataError, FastarmError, InputError
from ..fivebar import INPUT_COLUMNS, MEASUREMENT_COLUMNS, MOTOR_COLUMNS
from .measurements import Measurements, from_columns

__all__ = ["DEFAULT_TOPIC", "JOINT_STATE", "STORAGE_SUFFIXES", "read_joint_states"]

JOINT_STATE = "sensor_msgs/msg/JointState"
DEFAULT_TOPIC = "/joint_states"
STORAGE_SUFFIXES = (".db3", ".mcap")
"""Suffixes of the storage files a bag folder holds (sqlite3, MCAP); either can be read alone."""


def read_joint_states(
    path: str | os.PathLike[str],
    joints: Sequence[str] | None,
    topic: str = DEFAULT_TOPIC,
    measurement_columns: Sequence[str] = MEASUREMENT_COLUMNS,
    input_columns: Sequence[str] = INPUT_COLUMNS,
    motor_joints: Sequence[str] | None = None,
    motor_columns: Sequence[str] = MOTOR_COLUMNS,
) -> Measurements:
    """Read a ``sensor_msgs/msg/JointState`` topic of a ROS 2 bag as a measurement log.

    Parameters
    ----------
    path: the bag folder, or one of its storage files (``.db3`` or ``.mcap``).
    joints: the names, in the bag, of the model's measured joints, in the model's order
        (five-bar: the joints of link 1 and link 2). None raises an :class:`InputError` that
        lists the joint names of the topic's first message.
    topic: the JointState topic.
    measurement_columns: the position column of each joint in order, then the velocity
        column of each (five-bar ``q_l1, q_l2, dq_l1, dq_l2``).
    input_columns: the input column of each joint (five-bar ``u1, u2``), filled from effort.
    motor_joints: the names, in the bag, of the joints' motors, if the bag has them: their
        positions become the columns ``motor_columns`` (five-bar
        :data:`fastarm.fivebar.MOTOR_COLUMNS`; an arm ``q_m_<joint>``) and their efforts the
        inputs.

    Raises :class:`fastarm.DataError`, one line naming the bag, for: a path that is not a
    bag; a topic that is absent (the topics there are listed) or of another message type
    (named); a requested joint missing from a message, or a position, velocity or effort
    array whose length differs from the number of names (naming the message and its stamp);
    a topic without messages; a header stamp that occurs more than once; a truncated or
    corrupt bag or message; and any rule of :func:`~fastarm.io.measurements.from_columns`.
    :class:`fastarm.InputError` for ``joints`` that do not fit the model.
    """
    if len(measurement_columns) != 2 * len(input_columns):
        raise InputError("measurement_columns must be a position and a velocity column per input column")
    path = Path(path)
    _check_bag_path(path)
    if joints is not None:
        joints = _check_joints(path, joints, len(input_columns))
    motors = [] if motor_joints is None else _check_joints(path, motor_joints, len(input_columns))
    if joints is not None and set(motors) & set(joints):
        raise InputError(f"{path}: a joint is named both as a link and as a motor: {sorted(set(motors) & set(joints))}")
    requested = None if joints is None else [*joints, *motors]
    from rosbags.rosbag2 import Reader

    source = f"{path}, topic {topic}"
    reader = _call(path, "open", lambda: Reader(path))
    _call(path, "open", reader.open)
    try:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            found = ", ".join(f"{c.topic} ({c.msgtype})" for c in sorted(reader.connections, key=lambda c: c.topic))
            raise DataError(f"{path}: no topic {topic} in the bag; its topics: {found or 'none'}")
        types = sorted({c.msgtype for c in connections})
        if types != [JOINT_STATE]:
            raise DataError(f"{source}: message type {', '.join(types)}, expected {JOINT_STATE}")
        stamps, fields, effort_complete = _collect(path, source, _raw_messages(path, reader, connections), requested)
    finally:
        _call(path, "close", reader.close)
    if not stamps:
        raise DataError(f"{source}: the topic has no messages")
    assert joints is not None, "_collect raises InputError for joints=None at the first message"
    order, reordered = _sorted_by_stamp(source, np.frombuffer(stamps, dtype=np.int64))
    ns = np.frombuffer(stamps, dtype=np.int64)[order]
    seconds, nanoseconds = np.divmod(ns, 1_000_000_000)
    positions, velocities, efforts = fields
    n = len(joints)
    links = list(zip(joints, positions[:n], strict=True))
    motor = list(zip(motors, positions[n:], strict=True))
    torque = list(zip(motors, efforts[n:], strict=True)) if motors else list(zip(joints, efforts[:n], strict=True))
    columns = {"t": seconds.astype(np.float64) + nanoseconds * 1e-9}
    described = {"t": "header.stamp (t)"}
    for kind, series, names in (
        ("position", links, measurement_columns[:n]),
        ("velocity", list(zip(joints, velocities[:n], strict=True)), measurement_columns[n:]),
        ("position", motor, motor_columns[: len(motor)]),
        *((("effort", torque, input_columns),) if effort_complete else ()),
    ):
        for (joint, column), name in zip(series, names, strict=True):
            columns[name] = np.frombuffer(column, dtype=np.float64)[order]
            described[name] = f"joint '{joint}' {kind} ({name})"

    def place(row: int, name: str) -> str:
        return f"{source}, message {int(order[row])} ({_stamp(int(ns[row]))}), {described[name]}"

    return from_columns(source, columns, place, measurement_columns, input_columns, reordered=reordered)


def _check_bag_path(path: Path) -> None:
    if not path.exists():
        raise DataError(f"{path}: no such file or folder")
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise DataError(f"{path}: not a ROS 2 bag (the folder has no metadata.yaml)")
    elif path.suffix.lower() not in STORAGE_SUFFIXES:
        raise DataError(f"{path}: not a ROS 2 bag (expected a bag folder or a {' or '.join(STORAGE_SUFFIXES)} file)")


def _check_joints(path: Path, joints: Sequence[str], expected: int) -> list[str]:
    joints = [str(name) for name in joints]
    if len(joints) != expected or not all(joints):
        raise InputError(f"{path}: give {expected} joint names (the model's measured joints, in order), got {joints}")
    duplicated = sorted({name for name in joints if joints.count(name) > 1})
    if duplicated:
        raise InputError(f"{path}: joint name(s) given twice: {', '.join(duplicated)}")
    return joints


def _collect(path: Path, source: str, raws: Iterator[bytes], joints: list[str] | None):
    """Stream the messages; keep the stamps (int64 ns) and the joints' numbers (float64)."""
    typestore = _typestore()
    stamps = array.array("q")
    fields = None
    effort_complete = True
    cached_names: list[str] | None = None
    indices: list[int] = []
    for k, raw in enumerate(raws):
        try:
            message = typestore.deserialize_cdr(raw, JOINT_STATE)
        except Exception as error:  # rosbags raises SerdeError and others for bad bytes
            raise DataError(
                f"{source}, message {k}: cannot decode the message, the bag is corrupt ({_one_line(error)})"
            ) from None
        stamp = message.header.stamp
        ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
        names = list(message.name)
        where = f"{source}, message {k} ({_stamp(ns)})"
        if joints is None:
            raise InputError(
                f"{source}: give the joint names to use (joints, --joints NAME,NAME); "
                f"the first message has the joints {', '.join(names) or 'none'}"
            )
        if fields is None:
            fields = tuple([array.array("d") for _ in joints] for _ in range(3))
        if names != cached_names:
            indices = []
            for joint in joints:
                count = names.count(joint)
                if count != 1:
                    problem = "is missing" if count == 0 else f"appears {count} times"
                    raise DataError(
                        f"{where}: joint '{joint}' {problem} (joints in the message: {', '.join(names) or 'none'})"
                    )
                indices.append(names.index(joint))
            cached_names = names
        for kind, values, columns in zip(
            ("position", "velocity", "effort"),
            (message.position, message.velocity, message.effort),
            fields,
            strict=True,
        ):
            if kind == "effort" and not effort_complete:
                continue
            if len(values) == 0:
                if kind == "effort":
                    effort_complete = False
                    continue
                for column in columns:
                    column.append(np.nan)
            elif len(values) != len(names):
                raise DataError(f"{where}: {len(values)} {kind} values for {len(names)} joint names")
            else:
                for column, i in zip(columns, indices, strict=True):
                    column.append(values[i])
        stamps.append(ns)
    return stamps, fields, effort_complete


def _sorted_by_stamp(source: str, ns: np.ndarray) -> tuple[np.ndarray, int]:
    """Stable order by stamp and the number of messages stamped earlier than one before them."""
    order = np.argsort(ns, kind="stable")
    reordered = int(np.count_nonzero(ns < np.maximum.accumulate(ns)))
    sorted_ns = ns[order]
    equal = np.flatnonzero(sorted_ns[1:] == sorted_ns[:-1])
    if equal.size:
        first = int(equal[0])
        same = np.flatnonzero(ns == sorted_ns[first])
        others = np.unique(sorted_ns[equal]).size - 1
        more = f" (and {others} more duplicated stamps)" if others else ""
        raise DataError(
            f"{source}: duplicated header stamp ({_stamp(int(sorted_ns[first]))}) in messages "
            f"{', '.join(str(int(i)) for i in same)}{more}"
        )
    return order, reordered


def _raw_messages(path: Path, reader, connections) -> Iterator[bytes]:
    messages = reader.messages(connections=connections)
    while True:
        try:
            _connection, _timestamp, raw = next(messages)
        except StopIteration:
            return
        except Exception as error:  # rosbags' ReaderError, the sqlite and MCAP layers' errors
            raise DataError(f"{path}: cannot read the bag, it is truncated or corrupt ({_one_line(error)})") from None
        yield raw


def _call(path: Path, what: str, function):
    try:
        return function()
    except FastarmError:
        raise
    except Exception as error:  # rosbags' ReaderError, the sqlite and MCAP layers' errors
        raise DataError(f"{path}: cannot {what} the bag, it is truncated or corrupt ({_one_line(error)})") from None


@functools.cache
def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _stamp(ns: int) -> str:
    seconds, nanoseconds = divmod(ns, 1_000_000_000)
    return f"stamp sec={seconds} nanosec={nanoseconds}"


def _one_line(error: BaseException) -> str:
    return " ".join(f"{type(error).__name__}: {error}".split())
