"""The bad-input catalogue: one table of every kind of bad input fastarm is tested against, on
every surface it reaches (CSV, Parquet and ROS 2 bag logs, TOML parameter files, Python
arguments, the command line, the C ABI), and what the user gets for it.

Each :class:`Case` names its kind, its surface, how the bad input is made and passed, the
documented outcome (a ``fastarm.errors`` exception; exit code 2 on the command line; a
``FASTARM_STATUS_*`` code and message in C) and a fragment of the message. Checked for every
case: that outcome and message, never a panic or a traceback; on the command line exactly one
``fastarm: error:`` line (argparse's usage line and ``fastarm CMD: error:`` line for usage
errors), exit code 2, and no output file or temporary file left behind. Every file case runs
twice: through the Python API and through ``fastarm estimate`` / ``simulate`` / ``trajectory``.

The section "Bad input: what each kind gets" of docs/reliability.md is this catalogue grouped by
kind; a test keeps the two equal (``python tests/test_bad_input_catalogue.py`` prints the table).
"""

from __future__ import annotations

import ctypes
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import fastarm
from fastarm import fivebar_control, montecarlo, par2, sweep
from fastarm.errors import DataError, GeometryError, InputError, ParameterError
from fastarm.io import read_log
from test_log_formats import TYPESTORE, joint_state, write_bag

ROOT = Path(__file__).resolve().parents[1]
FASTARM = Path(sys.executable).parent / "fastarm"
LIBRARY = Path(os.environ.get("FASTARM_CAPI_LIBRARY", ROOT / "target" / "release" / "libfastarm.so"))
JOINTS = ("elbow_a", "elbow_b")
HEADER = "t,q_l1,q_l2,dq_l1,dq_l2"
GOOD_CSV = HEADER + "\n0,1.5,3.1,0,0\n0.014,1.5,3.1,0,0\n0.028,1.5,3.1,0,0\n"
T = np.arange(5) * 0.014
Z = np.tile([1.5, 3.1, 0.0, 0.0], (5, 1))
STATUS = {
    "FASTARM_STATUS_OK": 0,
    "FASTARM_STATUS_PARAMETER_ERROR": 1,
    "FASTARM_STATUS_INPUT_ERROR": 2,
    "FASTARM_STATUS_NUMERICAL_ERROR": 3,
    "FASTARM_STATUS_GEOMETRY_ERROR": 4,
    "FASTARM_STATUS_NULL_POINTER": 10,
    "FASTARM_STATUS_WRONG_SIZE": 11,
    "FASTARM_STATUS_PANIC": 20,
}


@dataclass(frozen=True)
class Case:
    """One bad input.

    kind: what is wrong, from a short vocabulary (the rows of docs/reliability.md's table).
    surface: ``CSV``, ``Parquet``, ``bag``, ``TOML``, ``Python``, ``CLI`` or ``C``.
    expected: the exception type (API), 2 (CLI), or a ``FASTARM_STATUS_*`` name (C).
    fragment: text the message must contain.
    api: ``api(tmp)`` makes the input in the folder ``tmp`` and calls the Python API (file and
        Python cases); C cases: ``api(lib)`` returns the status of the bad call.
    cli: ``cli(tmp)`` makes the input and returns the command line (after ``fastarm``) and the
        output path that must not appear; for file cases it is the same input as ``api``'s.
    usage: the command line error is argparse's (usage line, then ``fastarm CMD: error:``).
    """

    kind: str
    surface: str
    expected: type | int | str
    fragment: str
    api: Callable | None = field(default=None, repr=False)
    cli: Callable | None = field(default=None, repr=False)
    usage: bool = False

    @property
    def name(self) -> str:
        return f"{self.surface}: {self.kind}: {self.fragment}"


# -- making bad files ---------------------------------------------------------------------------


def _text_file(name: str, content: str | bytes) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        path = tmp / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return path

    return make


def _parquet(
    columns: dict | None = None, cut: bool = False, raw: bytes | None = None, only: tuple[str, ...] | None = None
) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        path = tmp / "log.parquet"
        if raw is not None:
            path.write_bytes(raw)
            return path
        base = {"t": [0.0, 0.1, 0.2], "q_l1": [1.0] * 3, "q_l2": [1.0] * 3, "dq_l1": [0.0] * 3, "dq_l2": [0.0] * 3}
        table = {**base, **(columns or {})}
        pq.write_table(pa.table({k: v for k, v in table.items() if only is None or k in only}), path)
        if cut:
            content = path.read_bytes()
            path.write_bytes(content[: len(content) // 2])
        return path

    return make


def _stamp(k: int) -> int:
    return 1_700_000_000 * 10**9 + k * 14_000_000


def _good_messages(n: int = 5) -> list[bytes]:
    return [joint_state(_stamp(k), JOINTS, (1.5, 3.1), (0.0, 0.0)) for k in range(n)]


def _bag(messages: Callable[[], list[bytes]] | None = None, cut: bool = False, **options) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        bag = write_bag(tmp / "bag", "sqlite3", _good_messages() if messages is None else messages(), **options)
        if cut:
            storage = next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
            content = storage.read_bytes()
            storage.write_bytes(content[: int(len(content) * 0.6)])
        return bag

    return make


def _float64_message(value: float) -> bytes:
    return TYPESTORE.serialize_cdr(TYPESTORE.types["std_msgs/msg/Float64"](data=value), "std_msgs/msg/Float64")


def _not_a_bag(tmp: Path) -> Path:
    (tmp / "folder").mkdir()
    return tmp / "folder"


# -- the four file surfaces: the same input through the API and through the command line ------


def _log_case(
    surface: str, kind: str, make: Callable[[Path], Path], fragment: str, expected: type = DataError, joints=JOINTS
) -> Case:
    joints = joints if surface == "bag" else None

    def cli(tmp: Path):
        out = tmp / "out.csv"
        return ["estimate", make(tmp), *(["--joints", ",".join(joints)] if joints else []), "--output", out], out

    return Case(kind, surface, expected, fragment, api=lambda tmp: read_log(make(tmp), joints=joints), cli=cli)


def csv(kind, content, fragment):
    return _log_case("CSV", kind, _text_file("log.csv", content), fragment)


def parquet(kind, make, fragment):
    return _log_case("Parquet", kind, make, fragment)


def bag(kind, make, fragment, expected=DataError, joints=JOINTS):
    return _log_case("bag", kind, make, fragment, expected, joints)


def toml(kind, content, fragment, model="fivebar", expected=ParameterError):
    make = _text_file(f"{model}.toml", content)
    module = par2 if model == "par2" else fastarm.fivebar

    def cli(tmp: Path):
        out = tmp / "out.csv"
        command = ["trajectory", "par2"] if model == "par2" else ["simulate", "fivebar", "--duration", "0.1"]
        return [*command, "--params", make(tmp), "--output", out], out

    return Case(kind, "TOML", expected, fragment, api=lambda tmp: module.parameters(make(tmp)), cli=cli)


def python(kind, call, expected, fragment):
    return Case(kind, "Python", expected, fragment, api=lambda tmp: call())


def estimate(**changes):
    """``fastarm.estimate`` on a small valid log with ``changes``."""
    return lambda: fastarm.estimate(**{"t": T, "z": Z, **changes})


def cli(kind, arguments, fragment, usage=False, output="out.csv", setup=None):
    """A command line; ``{tmp}`` in an argument is the test's folder, ``{log}`` a valid CSV log
    in it, ``{output}`` the output path, which must not exist afterwards; ``setup(tmp)`` writes
    any other input file first."""

    def make(tmp: Path):
        (tmp / "log.csv").write_text(GOOD_CSV)
        if setup is not None:
            setup(tmp)
        folder = output(tmp) if callable(output) else tmp
        out = folder / (output if isinstance(output, str) else "out.csv")
        return [a.format(tmp=tmp, log=tmp / "log.csv", output=out) for a in arguments], out

    return Case(kind, "CLI", 2, fragment, cli=make, usage=usage)


def _urdf(joint=None, inertia='ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"', mass='<mass value="1"/>'):
    """A setup writing ``arm.urdf``, a one-joint arm, with the joint or the inertial replaced."""
    joint = joint or (
        '<joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/></joint>'
    )
    text = (
        '<?xml version="1.0"?>\n<robot name="arm">\n  <link name="base"/>\n'
        f'  <link name="arm"><inertial>{mass}<inertia {inertia}/></inertial></link>\n  {joint}\n</robot>\n'
    )
    return lambda tmp: (tmp / "arm.urdf").write_text(text)


def c_abi(kind, call, status, fragment):
    return Case(kind, "C", status, fragment, api=call)


# -- output folders that cannot be written --------------------------------------------------


def _file_as_folder(tmp: Path) -> Path:
    (tmp / "existing_file").write_text("not a folder\n")
    return tmp / "existing_file"


def _unwritable_folder(tmp: Path) -> Path:
    """A folder the current user cannot create files in. A read-only folder (mode 0555) stops
    ordinary users, but root bypasses permission bits (CI runs as root), and a read-only bind
    mount needs privileges a test should not take. sysfs refuses to create regular files for
    every user, root included (EACCES, or EROFS where /sys is mounted read-only): for root
    the folder is /sys. The case checks that creating a file there really fails."""
    if os.geteuid() != 0:
        folder = tmp / "read_only"
        folder.mkdir()
        folder.chmod(0o555)
    else:
        folder = Path("/sys")
    try:
        handle, probe = tempfile.mkstemp(dir=folder)
    except OSError:
        return folder
    os.close(handle)
    os.unlink(probe)
    raise AssertionError(f"{folder} is writable for this user: no folder without write permission to test with")


# -- C ABI through ctypes ----------------------------------------------------------------------


class CConfig(ctypes.Structure):
    _fields_ = [
        ("filter", ctypes.c_char_p),
        ("formulation", ctypes.c_char_p),
        ("repair", ctypes.c_char_p),
        ("initialisation", ctypes.c_char_p),
        ("alpha", ctypes.c_double),
        ("beta", ctypes.c_double),
        ("kappa", ctypes.c_double),
        ("innovation_gate", ctypes.c_double),
        ("initial_state", ctypes.POINTER(ctypes.c_double)),
        ("initial_state_len", ctypes.c_size_t),
        ("initial_covariance", ctypes.POINTER(ctypes.c_double)),
        ("initial_covariance_len", ctypes.c_size_t),
        ("process_noise", ctypes.POINTER(ctypes.c_double)),
        ("process_noise_len", ctypes.c_size_t),
        ("measurement_noise", ctypes.POINTER(ctypes.c_double)),
        ("measurement_noise_len", ctypes.c_size_t),
    ]


class CEstimate(ctypes.Structure):
    _fields_ = [
        ("time", ctypes.c_double),
        ("mean", ctypes.c_double * 12),
        ("standard_deviation", ctypes.c_double * 12),
        ("normalised_innovation_squared", ctypes.c_double),
        ("rows_used", ctypes.c_uint32),
        ("repairs", ctypes.c_uint64),
        ("largest_correction", ctypes.c_double),
        ("skipped_updates", ctypes.c_uint64),
        ("rejected_components", ctypes.c_uint64),
    ]


def _doubles(values) -> ctypes.Array:
    values = np.ravel(np.asarray(values, dtype=float))
    return (ctypes.c_double * len(values))(*values)


def c_create(**changes):
    """Create an estimator from the default config with ``changes`` (an array for a pointer
    field sets its length too; ``config=None`` / ``out=None`` pass NULL); returns the status."""

    def call(lib) -> int:
        config = CConfig()
        assert lib.fastarm_fivebar_estimator_default_config(ctypes.byref(config)) == 0
        keep = []
        for name, value in changes.items():
            if name in ("config", "out"):
                continue
            if name in ("initial_state", "initial_covariance", "process_noise", "measurement_noise"):
                array = _doubles(value)
                keep.append(array)
                setattr(config, name, ctypes.cast(array, ctypes.POINTER(ctypes.c_double)))
                setattr(config, f"{name}_len", len(array))
            else:
                setattr(config, name, value)
        handle = ctypes.c_void_p()
        status = lib.fastarm_fivebar_estimator_create(
            None if "config" in changes else ctypes.byref(config), None if "out" in changes else ctypes.byref(handle)
        )
        if handle:
            lib.fastarm_fivebar_estimator_destroy(handle)
        return status

    return call


def c_steps(*steps, read=None):
    """Create a default estimator, make ``steps`` (``(time, z, u)``; None = NULL pointer;
    ``estimator=None`` as a 4th element passes a NULL handle), then ``read`` ("out" or "null")
    if given; returns the status of the last call, after checking that every earlier one was OK."""

    def call(lib) -> int:
        config = CConfig()
        lib.fastarm_fivebar_estimator_default_config(ctypes.byref(config))
        handle = ctypes.c_void_p()
        assert lib.fastarm_fivebar_estimator_create(ctypes.byref(config), ctypes.byref(handle)) == 0
        statuses = []
        try:
            for time, z, u, *null_handle in steps:
                arrays = [None if v is None else _doubles(v) for v in (z, u)]
                statuses.append(
                    lib.fastarm_fivebar_estimator_step(
                        None if null_handle else handle,
                        ctypes.c_double(time),
                        arrays[0],
                        0 if z is None else len(arrays[0]),
                        arrays[1],
                        0 if u is None else len(arrays[1]),
                    )
                )
            if read is not None:
                out = CEstimate()
                statuses.append(
                    lib.fastarm_fivebar_estimator_read(handle, ctypes.byref(out) if read == "out" else None)
                )
        finally:
            lib.fastarm_fivebar_estimator_destroy(handle)
        assert all(s == 0 for s in statuses[:-1]), statuses
        return statuses[-1]

    return call


Z4, U2 = [1.5, 3.1, 0.0, 0.0], [2.0, 5.0]
NAN, INF = float("nan"), float("inf")

# -- the catalogue -------------------------------------------------------------------------------

CATALOGUE: list[Case] = [
    # CSV logs (fastarm.io.read_log; fastarm estimate LOG.csv)
    csv("empty file or no data", "", "empty file"),
    csv("empty file or no data", HEADER + "\n", "no data rows"),
    csv("truncated file", GOOD_CSV[:-7], "line 4: 3 cells, the header has 5"),
    csv("binary garbage", b"\x00\xff\xfe\x9c garbage \x81\n", "cannot read"),
    _log_case("CSV", "missing file", lambda tmp: tmp / "absent.csv", "absent.csv: no such file"),
    csv("missing column", "t,q_l1,dq_l1,dq_l2\n0,1,2,3\n", "missing column(s) q_l2"),
    csv("duplicated column", "t,t,q_l1,q_l2,dq_l1,dq_l2\n0,0,1,2,3,4\n", "duplicated column(s) t"),
    csv("row of the wrong length", HEADER + "\n0,1,2,3,4\n0.1,1,2,3,4,5\n", "line 3: 6 cells, the header has 5"),
    csv(
        "non-numeric value (wrong dtype)",
        HEADER + "\n0,1,2,3,4\n0.1,1,x,3,4\n",
        "line 3, column 'q_l2': 'x' is not a number",
    ),
    csv("Inf in data", HEADER + "\n0,1,2,3,4\n0.1,1,-inf,3,4\n", "line 3, column 'q_l2': '-inf' is infinite"),
    csv("NaN time", HEADER + "\n0,1,2,3,4\nnan,1,2,3,4\n", "line 3, column 't': the time must be a finite number"),
    csv(
        "duplicate timestamp",
        HEADER + "\n0,1,2,3,4\n0,1,2,3,4\n",
        "line 3, column 't': time 0.0 is not greater than the previous 0.0",
    ),
    csv(
        "decreasing timestamp",
        HEADER + "\n0.5,1,2,3,4\n0.2,1,2,3,4\n",
        "line 3, column 't': time 0.2 is not greater than the previous 0.5",
    ),
    _log_case("CSV", "unknown file format", _text_file("log.txt", GOOD_CSV), "unknown log format '.txt'"),
    # Parquet logs
    parquet(
        "empty file or no data",
        _parquet({k: pa.array([], pa.float64()) for k in ("t", "q_l1", "q_l2", "dq_l1", "dq_l2")}),
        "no data rows",
    ),
    parquet("truncated file", _parquet(cut=True), "truncated or corrupt"),
    parquet("binary garbage", _parquet(raw=b"PAR1\x00\xff\x13garbage" * 9), "not a readable Parquet file"),
    parquet("missing column", _parquet(only=("t", "q_l1")), "missing column(s) q_l2"),
    parquet(
        "non-numeric value (wrong dtype)",
        _parquet({"q_l2": ["a", "b", "c"]}),
        "column 'q_l2': type string is not a number type",
    ),
    parquet("Inf in data", _parquet({"dq_l1": [0.0, INF, 0.0]}), "row index 1, column 'dq_l1': 'inf' is infinite"),
    parquet("NaN time", _parquet({"t": [0.0, None, 0.2]}), "row index 1, column 't': the time must be a finite number"),
    parquet(
        "duplicate timestamp", _parquet({"t": [0.0, 0.1, 0.1]}), "row index 2, column 't': time 0.1 is not greater"
    ),
    parquet(
        "decreasing timestamp",
        _parquet({"t": [0.0, 0.2, 0.1]}),
        "row index 2, column 't': time 0.1 is not greater than the previous 0.2",
    ),
    # ROS 2 bags
    bag("empty file or no data", _bag(lambda: []), "the topic has no messages"),
    bag("truncated file", _bag(lambda: _good_messages(200), cut=True), "truncated or corrupt"),
    bag(
        "binary garbage",
        _bag(lambda: [*_good_messages(2), b"\x00\x01\x00\x00\xff\xff\xff\x7f"]),
        "message 2: cannot decode the message",
    ),
    bag("duplicate timestamp", _bag(lambda: [*_good_messages(3), _good_messages(3)[1]]), "duplicated header stamp"),
    bag("not a bag", _not_a_bag, "not a ROS 2 bag (the folder has no metadata.yaml)"),
    bag(
        "missing topic",
        _bag(topic="/arm/joint_states"),
        "no topic /joint_states in the bag; its topics: /arm/joint_states",
    ),
    bag(
        "wrong message type",
        _bag(lambda: [_float64_message(1.0)] * 2, msgtype="std_msgs/msg/Float64"),
        "message type std_msgs/msg/Float64, expected sensor_msgs/msg/JointState",
    ),
    bag(
        "missing joint",
        _bag(lambda: [*_good_messages(2), joint_state(_stamp(2), ["elbow_a"], (1.5,), (0.0,))]),
        "message 2 (stamp sec=1700000000 nanosec=28000000): joint 'elbow_b' is missing",
    ),
    bag(
        "wrong shape",
        _bag(lambda: [*_good_messages(2), joint_state(_stamp(2), JOINTS, (1.5, 3.1), (0.0,))]),
        "1 velocity values for 2 joint names",
    ),
    bag("joints not named", _bag(), "give the joint names to use", expected=InputError, joints=None),
    # TOML parameter files (fastarm.fivebar.parameters / par2.parameters; --params FILE)
    toml("unknown parameter name", "spring = 3\n", "unknown fivebar parameter 'spring'"),
    toml("unknown parameter name", "arm = 0.4\n", "unknown par2 parameter 'arm'", model="par2"),
    toml("non-numeric value (wrong dtype)", 'K1 = "stiff"\n', "fivebar parameter 'K1' must be a number, found string"),
    toml("non-numeric value (wrong dtype)", "[robot]\nK1 = 1\n", "parameter 'robot' must be a number, found table"),
    toml("NaN or Inf in settings", "K1 = nan\n", "fivebar parameter 'K1' = NaN: must be finite"),
    toml("NaN or Inf in settings", "m2 = -inf\n", "fivebar parameter 'm2' = -inf: must be finite"),
    toml("non-positive parameter", "J1 = -1.5\n", "'J1' = -1.5"),
    toml("non-positive parameter", "m1 = 0\n", "'m1' = 0"),
    toml("non-positive parameter", "l = -0.9\n", "'l' = -0.9", model="par2"),
    toml("inconsistent parameters", "lc4 = 0.2\n", "parallelogram condition"),
    toml("truncated file", "K1 = 120\nK2 = \n", "malformed parameter file"),
    toml("binary garbage", b"\xff\xfe\x00K1\x9c = 1\n", "cannot read parameter file", expected=DataError),
    Case(
        "missing file",
        "TOML",
        DataError,
        "cannot read parameter file",
        api=lambda tmp: fastarm.fivebar.parameters(tmp / "absent.toml"),
        cli=lambda tmp: (
            ["simulate", "fivebar", "--params", tmp / "absent.toml", "--output", tmp / "out.csv"],
            tmp / "out.csv",
        ),
    ),
    # Python arrays and settings (fastarm.estimate, simulate, par2.trajectory, fivebar.dynamics)
    python("empty file or no data", estimate(t=[], z=np.zeros((0, 4))), InputError, "t is empty"),
    python("wrong shape", estimate(z=Z[:, :3]), InputError, "z must have shape (5, 4), found (5, 3)"),
    python("wrong shape", estimate(t=T[:, None]), InputError, "t must be 1-dimensional"),
    python("wrong shape", estimate(x0=np.zeros(5)), InputError, "x0 must have shape (8,)"),
    python("wrong shape", estimate(u=np.zeros((5, 3))), InputError, "u must have shape (2,) or (5, 2)"),
    python(
        "wrong shape",
        lambda: fastarm.fivebar.dynamics("paper", np.zeros(3), [0, 0]),
        InputError,
        "state x has 3 values, expected 12",
    ),
    python(
        "non-numeric value (wrong dtype)",
        estimate(z=np.full(Z.shape, "a")),
        InputError,
        "z must be an array of numbers",
    ),
    python("non-numeric value (wrong dtype)", estimate(t={"a": 1}), InputError, "t must be"),
    python("NaN time", estimate(t=np.r_[T[:-1], NAN]), InputError, "row 4: time = NaN is not finite"),
    python(
        "Inf in data",
        estimate(z=np.where(np.eye(5, 4) > 0, INF, Z)),
        InputError,
        "measurement 0 = inf must be finite, or NaN",
    ),
    python(
        "duplicate timestamp",
        estimate(t=np.r_[T[:2], T[1:4]]),
        InputError,
        "row 2: time = 0.014 does not increase strictly",
    ),
    python("decreasing timestamp", estimate(t=T[::-1].copy()), InputError, "does not increase strictly"),
    python("NaN or Inf in settings", estimate(u=[NAN, 5.0]), InputError, "u has a non-finite value"),
    python(
        "NaN or Inf in settings",
        estimate(x0=np.full(8, NAN)),
        InputError,
        "initial state x0: entry 0 = NaN is not finite",
    ),
    python(
        "NaN or Inf in settings",
        estimate(Q=np.full(8, NAN)),
        InputError,
        "process noise covariance Q: entry (0, 0) = NaN",
    ),
    python("NaN or Inf in settings", estimate(beta=NAN), InputError, "beta = NaN: must be finite"),
    python("NaN or Inf in settings", lambda: fastarm.simulate(duration=NAN), InputError, "duration = nan"),
    python("NaN or Inf in settings", lambda: par2.trajectory(max_jerk=INF), InputError, "max_jerk = inf"),
    python("NaN or Inf in settings", estimate(params={"K1": NAN}), ParameterError, "'K1' = NaN: must be finite"),
    python(
        "negative covariance",
        estimate(R=-np.eye(4)),
        InputError,
        "measurement noise covariance R is not positive definite",
    ),
    python(
        "asymmetric covariance",
        estimate(P0=np.eye(8) + np.triu(np.ones((8, 8)), 1) * 0.1),
        InputError,
        "initial covariance P0 is not symmetric: entry (1, 0) = 0 but entry (0, 1) = 0.1",
    ),
    python(
        "non-positive-definite covariance",
        estimate(P0=np.ones((8, 8)) - 2 * np.eye(8)),
        InputError,
        "initial covariance P0 is not positive definite",
    ),
    python(
        "non-positive-definite covariance",
        estimate(Q=np.diag([1.0] * 7 + [-1e-3])),
        InputError,
        "process noise covariance Q is not positive semi-definite",
    ),
    python(
        "non-positive-definite covariance",
        estimate(R=np.zeros(4)),
        InputError,
        "R is not positive definite: eigenvalue 0 = 0e0",
    ),
    python("α ≤ 0 or NaN", estimate(alpha=0.0), InputError, "alpha = 0: must be a positive number"),
    python(
        "α ≤ 0 or NaN",
        estimate(alpha=-0.5, filter="ukf-additive"),
        InputError,
        "alpha = -0.5: must be a positive number",
    ),
    python("α ≤ 0 or NaN", estimate(alpha=NAN), InputError, "alpha = NaN: must be a positive number"),
    python(
        "unscented κ with L + κ ≤ 0",
        estimate(kappa=-20.0),
        InputError,
        "kappa = -20: must be finite with L + kappa > 0 (L = 20)",
    ),
    python("innovation gate ≤ 0", estimate(gate=0.0), InputError, "innovation gate threshold = 0"),
    python(
        "unknown model name",
        lambda: fastarm.estimate("scara", t=T, z=Z),
        InputError,
        "unknown model 'scara'; known models: fivebar",
    ),
    python(
        "unknown filter name",
        estimate(filter="kf"),
        InputError,
        "unknown filter 'kf'; choose one of: ekf, ukf, ukf-additive",
    ),
    python(
        "unknown formulation or repair name", estimate(formulation="mine"), InputError, "unknown formulation 'mine'"
    ),
    python("unknown formulation or repair name", estimate(repair="magic"), InputError, "unknown repair policy 'magic'"),
    python("unknown parameter name", estimate(params={"K9": 1.0}), ParameterError, "unknown fivebar parameter 'K9'"),
    python(
        "inconsistent parameters",
        lambda: fastarm.fivebar.parameters(lc4=0.2),
        ParameterError,
        "parallelogram condition",
    ),
    python(
        "bad sampling or timing", lambda: fastarm.simulate(dt=0.0), InputError, "dt = 0.0: must be a positive number"
    ),
    python("bad sampling or timing", lambda: fastarm.simulate(seed=-1), InputError, "seed = -1"),
    python("bad sampling or timing", lambda: par2.trajectory(dt=NAN), InputError, "sampling period = NaN"),
    python("bad sampling or timing", lambda: par2.trajectory(cycles=0), InputError, "cycles = 0"),
    python(
        "unreachable PAR2 target", lambda: par2.trajectory(end=(2.0, -0.95)), GeometryError, "out of reach of arm 1"
    ),
    python(
        "path through a singularity",
        lambda: par2.trajectory(start=(-0.5, -0.503), end=(0.2, -0.503)),
        GeometryError,
        "serial singularity",
    ),
    python("trajectory limit ≤ 0", lambda: par2.trajectory(max_velocity=0.0), InputError, "max_velocity = 0"),
    python("trajectory limit ≤ 0", lambda: par2.trajectory(max_acceleration=-1.0), InputError, "max_acceleration = -1"),
    python(
        "move beyond the limits in the time given",
        lambda: par2.trajectory(period=0.2),
        InputError,
        "takes 0.133180 s under these limits, more than half the period",
    ),
    Case(
        "option for another format",
        "Python",
        InputError,
        "apply to ROS 2 bags only",
        api=lambda tmp: read_log(_text_file("log.csv", GOOD_CSV)(tmp), topic="/joint_states"),
    ),
    # the command line (fastarm ...)
    cli(
        "output in a missing folder",
        ["estimate", "{log}", "--output", "{output}"],
        "does not exist",
        output=lambda tmp: tmp / "missing",
    ),
    cli(
        "output folder is a file",
        ["estimate", "{log}", "--output", "{output}"],
        "existing_file' does not exist",
        output=_file_as_folder,
    ),
    cli(
        "output folder without write permission",
        ["simulate", "fivebar", "--duration", "0.1", "--output", "{output}"],
        "cannot write",
        output=_unwritable_folder,
    ),
    cli(
        "smoothed output in a missing folder",
        ["estimate", "{log}", "--smooth", "--output", "{output}"],
        "does not exist",
        output=lambda tmp: tmp / "missing",
    ),
    cli(
        "smoothed output folder without write permission",
        ["estimate", "{log}", "--smooth", "--output", "{output}"],
        "cannot write the smoother's temporary files",
        output=_unwritable_folder,
    ),
    cli(
        "unknown file format",
        ["estimate", "{log}", "--output", "{tmp}/out.json"],
        "unknown output format '.json'",
        output="out.json",
    ),
    cli("missing file", ["estimate", "{tmp}/absent.csv", "--output", "{output}"], "absent.csv: no such file"),
    cli("unknown model name", ["simulate", "scara", "--output", "{output}"], "invalid choice: 'scara'", usage=True),
    cli(
        "URDF joint without its child link",
        ["simulate", "robot", "--robot", "{tmp}/arm.urdf", "--output", "{output}"],
        "arm.urdf:5: <joint 'shoulder'>: joint without <child link=…>",
        setup=_urdf(joint='<joint name="shoulder" type="revolute"><parent link="base"/></joint>'),
    ),
    cli(
        "URDF inertia not positive definite",
        ["simulate", "robot", "--robot", "{tmp}/arm.urdf", "--output", "{output}"],
        "arm.urdf:4: <link 'arm'>:",
        setup=_urdf(inertia='ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="-1"'),
    ),
    cli(
        "URDF inertial without mass",
        ["simulate", "robot", "--robot", "{tmp}/arm.urdf", "--output", "{output}"],
        "arm.urdf:4: <link 'arm'>: <inertial> has no <mass>",
        setup=_urdf(mass=""),
    ),
    cli(
        "arm log without its torque columns",
        ["estimate", "{tmp}/arm.csv", "--robot", "{tmp}/arm.urdf", "--output", "{output}"],
        "missing the applied torque column(s) tau_shoulder",
        setup=lambda tmp: (_urdf()(tmp), (tmp / "arm.csv").write_text("t,q_shoulder\n0,0\n0.001,0\n")),
    ),
    cli(
        "unknown filter name",
        ["estimate", "{log}", "--filter", "kf", "--output", "{output}"],
        "invalid choice: 'kf'",
        usage=True,
    ),
    cli(
        "unknown parameter name",
        ["simulate", "fivebar", "--set", "K9=1", "--output", "{output}"],
        "unknown fivebar parameter 'K9'",
    ),
    cli(
        "non-numeric value (wrong dtype)",
        ["estimate", "{log}", "--q-diag", "1,a", "--output", "{output}"],
        "argument --q-diag: expected comma-separated numbers, got '1,a'",
        usage=True,
    ),
    cli(
        "non-numeric value (wrong dtype)",
        ["simulate", "fivebar", "--set", "K1", "--output", "{output}"],
        "expected NAME=NUMBER, got 'K1'",
        usage=True,
    ),
    cli(
        "wrong shape",
        ["estimate", "{log}", "--r-diag", "1,2,3", "--output", "{output}"],
        "R must have shape (4, 4) or (4,), found (3,)",
    ),
    cli(
        "α ≤ 0 or NaN",
        ["estimate", "{log}", "--alpha", "0", "--output", "{output}"],
        "alpha = 0: must be a positive number",
    ),
    cli("α ≤ 0 or NaN", ["estimate", "{log}", "--alpha", "nan", "--output", "{output}"], "alpha = NaN"),
    cli(
        "NaN or Inf in settings",
        ["simulate", "fivebar", "--set", "K1=nan", "--output", "{output}"],
        "'K1' = NaN: must be finite",
    ),
    cli(
        "NaN or Inf in settings",
        ["estimate", "{log}", "--p0-diag", ",".join(["1"] * 7 + ["inf"]), "--output", "{output}"],
        "initial covariance P0: entry (7, 7) = inf is not finite",
    ),
    cli(
        "innovation gate ≤ 0",
        ["estimate", "{log}", "--gate", "-1", "--output", "{output}"],
        "innovation gate threshold = -1",
    ),
    cli("bad sampling or timing", ["simulate", "fivebar", "--dt", "-1", "--output", "{output}"], "dt = -1.0"),
    cli(
        "option for another format",
        ["estimate", "{log}", "--topic", "/joint_states", "--output", "{output}"],
        "apply to ROS 2 bags only",
    ),
    cli(
        "unreachable PAR2 target",
        ["trajectory", "par2", "--end", "2", "-0.95", "--output", "{output}"],
        "out of reach of arm 1",
    ),
    cli("trajectory limit ≤ 0", ["trajectory", "par2", "--a-max", "0", "--output", "{output}"], "max_acceleration = 0"),
    cli(
        "move beyond the limits in the time given",
        ["trajectory", "par2", "--period", "0.2", "--output", "{output}"],
        "more than half the period",
    ),
    # work that multiplies the user's numbers: refused before anything large is allocated
    cli(
        "work beyond a stated limit",
        ["sweep", "{tmp}/big.toml", "--output", "{output}"],
        "400000000 tasks (axes × controllers × observers × repetitions) exceed the limit of 1000000",
        output="big_sweep",
        setup=lambda tmp: (tmp / "big.toml").write_text("repetitions = 100000000\n[axes]\nacceleration_g = [5, 10]\n"),
    ),
    python(
        "work beyond a stated limit",
        lambda: sweep.parse({"axes": {"acceleration_g": {"start": 1, "stop": 2, "num": 10**12}}}),
        InputError,
        "num = 1000000000000 points, more than a sweep's 1000000 tasks",
    ),
    python(
        "work beyond a stated limit",
        lambda: montecarlo.run(runs=10**9, show_progress=False),
        InputError,
        "runs = 1000000000: more than 10000000",
    ),
    python("work beyond a stated limit", lambda: par2.trajectory(cycles=10**9), InputError, "at most 50000000"),
    python("work beyond a stated limit", lambda: fastarm.simulate(duration=1e9), InputError, "more than the 100000000"),
    cli(
        "a value that begins with a minus sign",
        ["estimate", "{log}", "--q-diag", "-1,1,1,1,1,1,1,1", "--output", "{output}"],
        "goes after '=': --q-diag=-1,...",
        usage=True,
    ),
    # noise settings and sensor faults
    cli(
        "a time ≤ 0",
        ["estimate", "{log}", "--q-period", "0", "--output", "{output}"],
        "process noise period = 0 s: must be a positive time",
    ),
    cli(
        "a time ≤ 0",
        ["estimate", "{log}", "--stuck-after=-1", "--output", "{output}"],
        "--stuck-after = -1.0: must be a time in s, or 0 for no detection",
    ),
    cli(
        "unknown key in a settings file",
        ["estimate", "{log}", "--noise", "{tmp}/noise.toml", "--output", "{output}"],
        "unknown key(s) proces_noise",
        setup=lambda tmp: (tmp / "noise.toml").write_text('formulation = "consistent"\nproces_noise = [[1.0]]\n'),
    ),
    cli(
        "wrong shape",
        ["estimate", "{log}", "--noise", "{tmp}/noise.toml", "--output", "{output}"],
        "Q must have shape (8, 8) or (8,), found (2, 2)",
        setup=lambda tmp: (tmp / "noise.toml").write_text(
            'formulation = "consistent"\nprocess_noise = [[1.0, 0.0], [0.0, 1.0]]\n'
        ),
    ),
    cli(
        "settings that contradict each other",
        ["estimate", "{log}", "--noise", "{tmp}/noise.toml", "--q-diag", "1,1,1,1,1,1,1,1", "--output", "{output}"],
        "--noise gives the covariances: leave out --q-diag",
        setup=lambda tmp: (tmp / "noise.toml").write_text(
            'formulation = "consistent"\nprocess_noise_diagonal = [1.0]\n'
        ),
    ),
    cli(
        "work beyond a stated limit",
        ["tune", "{log}", "--max-evaluations", "0", "--output", "{output}"],
        "--max-evaluations = 0: must be at least 1",
        output="noise.toml",
    ),
    # five-bar tracking control
    cli(
        "unknown controller name",
        ["control", "fivebar", "--controller", "lqr", "--output", "{output}"],
        "invalid choice: 'lqr'",
        usage=True,
    ),
    cli(
        "bad sampling or timing",
        ["control", "fivebar", "--dt", "0.00005", "--duration", "0.01", "--output", "{output}"],
        "plant step = 0.0001 s: must be <= the sample period 0.00005 s",
    ),
    cli(
        "encoder resolution out of range",
        ["control", "fivebar", "--encoder-bits", "0", "--duration", "1", "--output", "{output}"],
        "encoder bits = 0: must be 1 to 32",
    ),
    cli(
        "parameter error out of range",
        ["control", "fivebar", "--parameter-error", "1.5", "--duration", "1", "--output", "{output}"],
        "parameter error = 1.5: must be in [0, 1)",
    ),
    cli(
        "NaN or Inf in settings",
        ["control", "fivebar", "--torque-limit", "nan", "--duration", "1", "--output", "{output}"],
        "torque limit = NaN: must be a positive number",
    ),
    cli(
        "reference file with too few samples",
        ["control", "fivebar", "--trajectory", "{tmp}/short.csv", "--output", "{output}"],
        "a degree-5 spline needs at least 6",
        setup=lambda tmp: (tmp / "short.csv").write_text("t,q_d1,q_d2\n0,1,2\n1,1,3\n"),
    ),
    cli(
        "decreasing timestamp",
        ["control", "fivebar", "--trajectory", "{tmp}/back.csv", "--output", "{output}"],
        "column 't': time 0.5 is not greater than the previous 1.0",
        setup=lambda tmp: (tmp / "back.csv").write_text("t,q_d1,q_d2\n0,1,2\n1,1,2\n0.5,1,2\n"),
    ),
    # identification
    cli(
        "missing column",
        ["identify", "fivebar", "{log}", "--output", "{output}"],
        "no torque columns u1, u2",
        output="out.toml",
    ),
    cli(
        "bad sampling or timing",
        ["identify", "fivebar", "{tmp}/uneven.csv", "--output", "{output}"],
        "the log's times are not uniformly spaced",
        output="out.toml",
        setup=lambda tmp: (tmp / "uneven.csv").write_text(
            "t,q_l1,q_l2,q_m1,q_m2,u1,u2\n"
            + "".join(f"{t},1,2,1,2,0,0\n" for t in (0.0, 0.001, 0.002, 0.0035, 0.0045, 0.0055))
        ),
    ),
    cli(
        "unknown method name",
        ["identify", "fivebar", "{log}", "--method", "magic", "--output", "{output}"],
        "invalid choice: 'magic'",
        usage=True,
        output="out.toml",
    ),
    cli(
        "missing column",
        ["identify", "par2", "{log}", "--output", "{output}"],
        "missing column(s) q1, q2, tau1, tau2",
        output="out.toml",
    ),
    toml("conflicting parameters", "d11 = 2.5\nI1 = 1.5\n", "'d11' stands in for the link data"),
    cli(
        "excitation beyond the limits",
        ["trajectory", "fivebar", "--excitation", "--torque-limit", "0.1", "--output", "{output}"],
        "below the gravity torque",
    ),
    python(
        "NaN or Inf in data",
        lambda: fivebar_control.run(trajectory=(np.arange(8.0), np.full((8, 2), np.nan)), duration=1.0),
        InputError,
        "reference sample 0: time 0 s, position [NaN, NaN]: must be finite",
    ),
    python(
        "unknown setting name",
        lambda: fivebar_control.run(duration=1.0, poles=4),
        InputError,
        "unknown setting(s) poles",
    ),
    # the C ABI (target/release/libfastarm.so through ctypes; tests/c/test_capi.c does the same in C)
    c_abi("NULL pointer", c_create(config=None), "FASTARM_STATUS_NULL_POINTER", "config is NULL"),
    c_abi("NULL pointer", c_create(out=None), "FASTARM_STATUS_NULL_POINTER", "out is NULL"),
    c_abi("NULL pointer", c_steps((0.0, Z4, U2, None)), "FASTARM_STATUS_NULL_POINTER", "estimator is NULL"),
    c_abi("NULL pointer", c_steps((0.0, None, U2)), "FASTARM_STATUS_NULL_POINTER", "measurement is NULL"),
    c_abi(
        "unknown filter name",
        c_create(filter=b"kalman"),
        "FASTARM_STATUS_INPUT_ERROR",
        "unknown filter 'kalman'; choose one of: ekf, ukf, ukf-additive",
    ),
    c_abi("NULL pointer", c_create(filter=None), "FASTARM_STATUS_NULL_POINTER", "filter is NULL"),
    c_abi(
        "unknown formulation or repair name",
        c_create(formulation=b"both"),
        "FASTARM_STATUS_INPUT_ERROR",
        "unknown formulation 'both'",
    ),
    c_abi(
        "unknown formulation or repair name",
        c_create(repair=b"fix"),
        "FASTARM_STATUS_INPUT_ERROR",
        "unknown repair policy 'fix'",
    ),
    c_abi("α ≤ 0 or NaN", c_create(alpha=NAN), "FASTARM_STATUS_INPUT_ERROR", "alpha = NaN"),
    c_abi("α ≤ 0 or NaN", c_create(alpha=-1e-3), "FASTARM_STATUS_INPUT_ERROR", "alpha = -0.001"),
    c_abi(
        "innovation gate ≤ 0",
        c_create(innovation_gate=-4.0),
        "FASTARM_STATUS_INPUT_ERROR",
        "innovation gate threshold = -4",
    ),
    c_abi(
        "NaN or Inf in settings",
        c_create(innovation_gate=NAN),
        "FASTARM_STATUS_INPUT_ERROR",
        "innovation gate threshold = NaN",
    ),
    c_abi(
        "NaN or Inf in settings",
        c_create(process_noise=np.diag([INF] + [1.0] * 7)),
        "FASTARM_STATUS_INPUT_ERROR",
        "process noise covariance Q: entry (0, 0) = inf",
    ),
    c_abi("NaN or Inf in settings", c_steps((0.0, Z4, [NAN, 5.0])), "FASTARM_STATUS_INPUT_ERROR", "input u1 = NaN"),
    c_abi(
        "wrong shape",
        c_create(initial_state=[0.0, 0.0, 0.0]),
        "FASTARM_STATUS_WRONG_SIZE",
        "initial_state has length 3, expected 8",
    ),
    c_abi(
        "wrong shape", c_steps((0.0, Z4[:3], U2)), "FASTARM_STATUS_WRONG_SIZE", "measurement has length 3, expected 4"
    ),
    c_abi(
        "negative covariance",
        c_create(measurement_noise=-np.eye(4)),
        "FASTARM_STATUS_INPUT_ERROR",
        "measurement noise covariance R is not positive definite",
    ),
    c_abi(
        "asymmetric covariance",
        c_create(initial_covariance=np.eye(8) + np.triu(np.ones((8, 8)), 1)),
        "FASTARM_STATUS_INPUT_ERROR",
        "initial covariance P0 is not symmetric",
    ),
    c_abi("NaN time", c_steps((NAN, Z4, U2)), "FASTARM_STATUS_INPUT_ERROR", "time = NaN: must be finite"),
    c_abi(
        "Inf in data",
        c_steps((0.0, Z4, U2), (0.014, [INF, 0, 0, 0], U2)),
        "FASTARM_STATUS_INPUT_ERROR",
        "measurement 0 = inf: must be finite, or NaN",
    ),
    c_abi(
        "duplicate timestamp",
        c_steps((0.0, Z4, U2), (0.0, Z4, U2)),
        "FASTARM_STATUS_INPUT_ERROR",
        "time 0 is not greater than the previous step's 0",
    ),
    c_abi(
        "decreasing timestamp",
        c_steps((0.5, Z4, U2), (0.2, Z4, U2)),
        "FASTARM_STATUS_INPUT_ERROR",
        "time 0.2 is not greater than the previous step's 0.5",
    ),
    c_abi("read before the first step", c_steps(read="out"), "FASTARM_STATUS_INPUT_ERROR", "no step has been made yet"),
]

SURFACES = ("CSV", "Parquet", "bag", "TOML", "Python", "CLI", "C")


def outcome(case: Case) -> str:
    """What the user gets, as docs/reliability.md says it."""
    if case.surface == "C":
        return f"`{case.expected}`"
    if case.surface == "CLI":
        return "exit 2 (usage)" if case.usage else "exit 2"
    return f"`{case.expected.__name__}`" + (" / exit 2" if case.cli else "")


def catalogue_table() -> str:
    """The table of docs/reliability.md: one row per kind, what each surface gives, in catalogue order."""
    rows: dict[str, dict[str, list[str]]] = {}
    for case in CATALOGUE:
        outcomes = rows.setdefault(case.kind, {}).setdefault(case.surface, [])
        if outcome(case) not in outcomes:
            outcomes.append(outcome(case))
    lines = ["| kind | what each surface gives |", "|---|---|"]
    for kind, surfaces in rows.items():
        given = "; ".join(f"{surface}: {' or '.join(surfaces[surface])}" for surface in SURFACES if surface in surfaces)
        lines.append(f"| {kind} | {given} |")
    return "\n".join(lines)


API_CASES = [c for c in CATALOGUE if c.api is not None and c.surface != "C"]
CLI_CASES = [c for c in CATALOGUE if c.cli is not None]
C_CASES = [c for c in CATALOGUE if c.surface == "C"]


def test_the_catalogue_covers_at_least_30_kinds_on_every_surface():
    kinds = {case.kind for case in CATALOGUE}
    assert len(kinds) >= 30, sorted(kinds)
    assert {case.surface for case in CATALOGUE} == set(SURFACES)
    names = [case.name for case in CATALOGUE]
    assert len(names) == len(set(names)), "two cases with the same surface, kind and message"


def test_the_reliability_page_lists_the_catalogue():
    text = (ROOT / "docs" / "reliability.md").read_text(encoding="utf-8")
    assert "## Bad input: what each kind gets" in text, "docs/reliability.md has no bad-input section"
    section = text.split("## Bad input: what each kind gets", 1)[1].split("\n## ", 1)[0]
    assert catalogue_table() in section, (
        "docs/reliability.md out of date; print the table with: python tests/test_bad_input_catalogue.py"
    )


@pytest.mark.parametrize("case", API_CASES, ids=lambda c: c.name)
def test_api_raises_the_documented_error(case, tmp_path):
    with pytest.raises(case.expected) as caught:
        case.api(tmp_path)
    assert type(caught.value) is case.expected, f"{type(caught.value).__name__}: {caught.value}"
    assert case.fragment in str(caught.value), str(caught.value)
    if case.surface in ("CSV", "Parquet", "bag"):
        assert str(tmp_path) in str(caught.value), f"the error does not name the file: {caught.value}"


def _listing(folder: Path) -> set[str]:
    return set(os.listdir(folder)) if folder.is_dir() else set()


@pytest.mark.parametrize("case", CLI_CASES, ids=lambda c: c.name)
def test_cli_says_one_line_exits_2_and_writes_nothing(case, tmp_path):
    arguments, output = case.cli(tmp_path)
    before = {folder: _listing(folder) for folder in (tmp_path, output.parent)}
    result = subprocess.run([str(FASTARM), *map(str, arguments)], capture_output=True, text=True, timeout=120)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, f"exit {result.returncode}: {result.stderr}"
    assert "Traceback" not in result.stderr and "panicked" not in result.stderr, result.stderr
    if case.usage:
        errors = [line for line in lines if re.match(r"fastarm( \w+)?: error: ", line)]
        assert len(errors) == 1 and lines[0].startswith("usage: fastarm") and lines[-1] == errors[0], result.stderr
    else:
        assert len(lines) == 1 and lines[0].startswith("fastarm: error: "), result.stderr
    assert case.fragment in lines[-1], lines[-1]
    assert not output.exists(), f"{output} was written"
    for folder, names in before.items():
        left = sorted(_listing(folder) - names)
        assert not left, f"left behind in {folder}: {left}"


@pytest.fixture(scope="module")
def library():
    # Built by `make capi` (a prerequisite of `make test-python` through `c-example`).
    assert LIBRARY.exists(), f"{LIBRARY} is missing: run `make capi` first"
    lib = ctypes.CDLL(str(LIBRARY))
    lib.fastarm_last_error_message.restype = ctypes.c_char_p
    for name in ("default_config", "create", "step", "read", "reset"):
        getattr(lib, f"fastarm_fivebar_estimator_{name}").restype = ctypes.c_int
    lib.fastarm_fivebar_estimator_step.argtypes = [
        ctypes.c_void_p,
        ctypes.c_double,
        ctypes.c_void_p,
        ctypes.c_size_t,
        ctypes.c_void_p,
        ctypes.c_size_t,
    ]
    lib.fastarm_fivebar_estimator_destroy.argtypes = [ctypes.c_void_p]
    lib.fastarm_fivebar_estimator_destroy.restype = None
    return lib


@pytest.mark.parametrize("case", C_CASES, ids=lambda c: c.name)
def test_c_abi_returns_the_documented_status_and_message(case, library):
    status = case.api(library)
    message = library.fastarm_last_error_message().decode()
    assert status == STATUS[case.expected], (
        f"status {status}, expected {case.expected} ({STATUS[case.expected]}): {message}"
    )
    assert case.fragment in message, message


if __name__ == "__main__":
    print(catalogue_table())
