"""Any serial arm from its URDF: the rigid-body dynamics of its chain and, optionally, the
elasticity of its joints (issue #18; ``docs/rigid_body.md``).

The numerics are the Rust core's (``crates/fastarm-core/src/rigid_body``, Featherstone's
algorithms, checked against Pinocchio to 1e-10); this module reads the files and shapes the
arrays.

Example
-------
>>> from fastarm import robot
>>> arm = robot.load("panda.urdf", tip="panda_hand_tcp")  # doctest: +SKIP
>>> tau = arm.inverse_dynamics(q, dq, ddq)  # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core
from .errors import DataError, InputError

__all__ = ["ArmSimulation", "Robot", "load", "simulate"]

Source = str | os.PathLike[str]


def _read(source: Source, what: str, is_text: bool) -> tuple[str, str]:
    """``(text, name for errors)`` of a file path or of the text itself."""
    if isinstance(source, str) and is_text:
        return source, f"<{what} text>"
    path = Path(source)
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except OSError as error:
        raise DataError(f"{path}: cannot read {what} file ({error.strerror or error})") from None


def _looks_like_urdf(source: Source) -> bool:
    return isinstance(source, str) and source.lstrip().startswith("<")


def _looks_like_toml(source: Source) -> bool:
    return isinstance(source, str) and ("\n" in source or source.lstrip().startswith("["))


def _toml_of(table: Mapping[str, Mapping[str, float]]) -> str:
    """An elasticity mapping ``{joint: {key: value}}`` as TOML text (keys quoted, since joint
    names may hold dots)."""
    lines = []
    for joint, entry in table.items():
        lines.append(f"[{json.dumps(str(joint))}]")
        lines.extend(f"{json.dumps(str(key))} = {float(value)!r}" for key, value in entry.items())
    return "\n".join(lines) + "\n"


def _rows(value: object) -> tuple[np.ndarray, bool]:
    """``value`` as a C-contiguous float64 2-D array of rows, and whether it was one row."""
    array = np.asarray(value, dtype=np.float64)
    single = array.ndim == 1
    return np.ascontiguousarray(np.atleast_2d(array)), single


class Robot:
    """A serial chain of revolute and prismatic joints on a fixed base, read from a URDF.

    The rigid-body dynamics of the chain, with joint positions ``q`` (rad or m), velocities
    ``q̇``, accelerations ``q̈`` and joint torques ``τ`` (N m or N)::

        τ = M(q) q̈ + C(q, q̇) q̇ + g(q)

    ``M(q)`` the joint-space mass matrix (symmetric positive definite), ``C(q, q̇) q̇`` the
    Coriolis and centrifugal torques, ``g(q)`` the gravity torques. These are the rigid-body
    terms only (as Pinocchio's ``rnea``, ``crba``, ``aba`` and ``computeGeneralizedGravity``):
    no damping, friction or rotor inertia; the elasticity table holds those for the arm models.

    Every method takes one row (shape ``(dof,)``) or rows (shape ``(n, dof)``) and returns the
    same: a row per row.

    Attributes
    ----------
    name : the URDF's ``<robot name>``.
    joint_names : the chain's movable joints, base first (the order of every vector).
    dof : the number of movable joints (1 to 7).
    root_link, tip_link : the base frame and the tip frame of the chain.
    locked : ``{name: position}`` of the movable joints off the chain, locked there.
    gravity : the gravitational acceleration in the base frame, m/s².
    elastic : whether an elasticity table was given.
    elasticity : per joint name, the resolved ``stiffness`` K (N m/rad), ``damping`` D
        (N m s/rad), ``rotor_inertia`` B (kg m², link side), ``viscous_friction`` (N m s/rad),
        ``coulomb_friction`` (N m) and ``coulomb_velocity`` (rad/s); ``None`` if not elastic.
    file : the URDF file name used in errors.
    """

    def __init__(self, core: _core.Robot, file: str) -> None:
        self._core = core
        self.file = file

    @property
    def name(self) -> str:
        return self._core.name

    @property
    def joint_names(self) -> list[str]:
        return self._core.joint_names

    @property
    def dof(self) -> int:
        return self._core.dof

    @property
    def root_link(self) -> str:
        return self._core.links[0]

    @property
    def tip_link(self) -> str:
        return self._core.links[1]

    @property
    def locked(self) -> dict[str, float]:
        return dict(self._core.locked)

    @property
    def gravity(self) -> tuple[float, float, float]:
        return self._core.gravity

    @property
    def elastic(self) -> bool:
        return self._core.elastic

    @property
    def elasticity(self) -> dict[str, dict[str, float]] | None:
        return self._core.elasticity()

    def substeps(self, dt: float) -> int:
        """The RK4 sub-steps every filter's discrete map takes over a step of ``dt`` seconds: 1
        for a rigid arm; for an elastic one, enough for 20 steps per period of its fastest
        spring (``docs/rigid_body.md``, "Sub-steps")."""
        return self._core.substeps(dt)

    @property
    def kind(self) -> str:
        """``"elastic"`` with an elasticity table, else ``"rigid"``: the arm model the filters
        and the simulation run on."""
        return self._core.kind

    @property
    def state_names(self) -> list[str]:
        """The arm model's states by joint name: ``q_<joint>``, ``dq_<joint>``, ``d_<joint>``
        (rigid: the torque disturbance) or ``q_<joint>``, ``q_m_<joint>``, ``dq_<joint>``,
        ``dq_m_<joint>`` (elastic)."""
        return self._core.quantities()["states"]

    @property
    def measurement_names(self) -> list[str]:
        """The log columns the filters read: ``q_<joint>``, ``dq_<joint>`` (rigid); ``q_``,
        ``q_m_``, ``dq_``, ``dq_m_``, ``tau_sensor_<joint>`` (elastic). A log may lack any of
        them (a missing sensor)."""
        return self._core.quantities()["measurements"]

    @property
    def input_names(self) -> list[str]:
        """The applied torques ``tau_<joint>`` (N m, link side), each held until the next row."""
        return self._core.quantities()["inputs"]

    @property
    def output_names(self) -> list[str]:
        """The estimates: ``q_``, ``dq_``, ``ddq_``, ``tau_j_``, ``d_<joint>`` (rigid);
        ``q_``, ``dq_``, ``ddq_``, ``dddq_``, ``q_m_``, ``dq_m_``, ``tau_j_<joint>`` (elastic)."""
        return self._core.quantities()["outputs"]

    def inverse_dynamics(self, q: object, dq: object, ddq: object) -> np.ndarray:
        """Joint torques ``τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`` (recursive Newton-Euler,
        Featherstone 2008, Table 5.1).

        Parameters
        ----------
        q, dq, ddq : positions, velocities and accelerations, ``(dof,)`` or ``(n, dof)``.
        """
        (q_rows, single), (dq_rows, _), (ddq_rows, _) = _rows(q), _rows(dq), _rows(ddq)
        return self._shape(self._core.inverse_dynamics(q_rows, dq_rows, ddq_rows), single)

    def mass_matrix(self, q: object) -> np.ndarray:
        """The mass matrix ``M(q)``, kinetic energy ``½ q̇ᵀ M(q) q̇`` (composite rigid body,
        Featherstone 2008, Table 6.2): ``(dof, dof)`` for one row, ``(n, dof, dof)`` for rows."""
        rows, single = _rows(q)
        return self._shape(self._core.mass_matrix(rows), single)

    def forward_dynamics(self, q: object, dq: object, tau: object) -> np.ndarray:
        """Accelerations ``q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))`` (articulated body,
        Featherstone 2008, Table 7.1).

        Parameters
        ----------
        q, dq : positions and velocities, ``(dof,)`` or ``(n, dof)``.
        tau : joint torques (N m) or forces (N), same shape.
        """
        (q_rows, single), (dq_rows, _), (tau_rows, _) = _rows(q), _rows(dq), _rows(tau)
        return self._shape(self._core.forward_dynamics(q_rows, dq_rows, tau_rows), single)

    def gravity_torque(self, q: object) -> np.ndarray:
        """Gravity torques ``g(q) = ID(q, 0, 0)``: what holds the arm still at ``q``."""
        rows, single = _rows(q)
        return self._shape(self._core.gravity_torque(rows), single)

    @staticmethod
    def _shape(result: np.ndarray, single: bool) -> np.ndarray:
        return result[0] if single else result

    def __repr__(self) -> str:
        return repr(self._core)


def load(
    urdf: Source,
    *,
    tip: str | None = None,
    elasticity: Source | Mapping[str, Mapping[str, float]] | None = None,
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    locked: Mapping[str, float] | None = None,
) -> Robot:
    """Reads a serial arm from its URDF.

    Parameters
    ----------
    urdf : the URDF file's path, or its text (a ``str`` starting with ``<``).
    tip : the tip link; by default the end of the unique chain of movable joints (an error
        names the candidates when the joints branch, e.g. a gripper's fingers).
    elasticity : the elasticity table: a TOML file's path, its text (a ``str`` with a newline
        or starting with ``[``), or a mapping ``{joint: {key: value}}``; one table per chain
        joint with ``stiffness`` K (N m/rad, required), ``damping`` D (N m s/rad),
        ``rotor_inertia`` B (kg m², link side) or ``gear_ratio`` r and ``motor_inertia`` J_m
        (B = r² J_m), ``viscous_friction`` (N m s/rad), ``coulomb_friction`` (N m),
        ``coulomb_velocity`` (rad/s). See ``docs/rigid_body.md``.
    gravity : the gravitational acceleration in the base frame, m/s².
    locked : positions of movable joints off the chain (by name), locked there; others at 0.

    Raises
    ------
    DataError : a file that cannot be read (names it).
    ParameterError : a malformed or unsupported URDF (``file:line: <element 'name'>: ...``), a
        chain of more than 7 joints, a bad elasticity table (names the joint and key).
    """
    text, file = _read(urdf, "URDF", _looks_like_urdf(urdf))
    table_text, table_file = None, "elasticity"
    if isinstance(elasticity, Mapping):
        table_text, table_file = _toml_of(elasticity), "<elasticity mapping>"
    elif elasticity is not None:
        table_text, table_file = _read(elasticity, "elasticity", _looks_like_toml(elasticity))
    g = tuple(float(v) for v in gravity)
    if len(g) != 3:
        raise InputError(f"gravity must have 3 components, found {len(g)}")
    core = _core.Robot(
        text,
        file,
        tip=tip,
        locked=[(str(name), float(q)) for name, q in (locked or {}).items()],
        gravity=(g[0], g[1], g[2]),
        elasticity=table_text,
        elasticity_file=table_file,
    )
    return Robot(core, file)


@dataclass(frozen=True)
class ArmSimulation:
    """A simulated log of an arm (:func:`simulate`): named columns of one table.

    Attributes
    ----------
    columns : ``t``; the measured columns the sensors give (``q_<joint>``, and for an elastic
        arm ``q_m_<joint>``; ``dq_``, ``dq_m_``, ``tau_sensor_<joint>`` when asked for); the
        applied torques ``tau_<joint>``, each held until the next row; the truth ``true_q_``,
        ``true_dq_``, ``true_ddq_<joint>`` and, elastic, ``true_dddq_``, ``true_q_m_``,
        ``true_dq_m_<joint>``.
    table : ``(rows, len(columns))`` values.
    robot : the arm.
    """

    columns: tuple[str, ...]
    table: np.ndarray
    robot: Robot

    @property
    def t(self) -> np.ndarray:
        return self.table[:, 0]

    def column(self, name: str) -> np.ndarray:
        """The column ``name``."""
        if name not in self.columns:
            raise InputError(f"no column {name!r}; the columns are: {', '.join(self.columns)}")
        return self.table[:, self.columns.index(name)]

    @property
    def measurements(self) -> np.ndarray:
        """``(rows, m)`` in the order of :attr:`Robot.measurement_names`, NaN for a sensor the
        simulation has not."""
        names = self.robot.measurement_names
        return np.column_stack([self.column(n) if n in self.columns else np.full(self.t.size, np.nan) for n in names])

    @property
    def inputs(self) -> np.ndarray:
        """``(rows, dof)`` applied torques."""
        return np.column_stack([self.column(name) for name in self.robot.input_names])


def simulate(
    robot: Robot,
    *,
    trajectory: str | os.PathLike[str] | tuple[object, object] = "sine",
    duration: float = 10.0,
    dt: float = 1e-3,
    seed: int = 1,
    bandwidth: float = 5.0,
    link_bits: int | None = 16,
    motor_bits: int | None = 16,
    velocity_std: float | None = None,
    torque_std: float | None = None,
) -> ArmSimulation:
    """Simulate ``robot`` tracking a reference under its built-in controller, sampled every
    ``dt`` s: the truth and seeded sensors (``docs/rigid_body.md``, simulated logs).

    Parameters
    ----------
    trajectory : ``"sine"`` (every joint 0.3 rad at 0.3 Hz about the middle of its limits, or
        0 without limits, phases staggered by 2π/dof), a CSV file with columns ``t`` and
        ``q_d_<joint>`` for every joint, or ``(t, q_d)`` arrays (``q_d`` of shape
        ``(len(t), dof)``); samples are fitted by a quintic spline.
    duration, dt : the run's length and sample period (s).
    seed : the sensor noise seed.
    bandwidth : the controller's bandwidth (Hz): computed torque on a rigid arm, a motor PD
        with the static feed-forward on an elastic one.
    link_bits, motor_bits : encoder resolution (bits per turn; None: no such encoder; motor
        encoders on elastic arms only, on the link side of the gear).
    velocity_std : link and motor velocity sensors' noise (rad/s); None: no velocity sensors.
    torque_std : joint-torque sensors' noise (N m, elastic arms); None: none.
    """
    reference = None if isinstance(trajectory, str) and trajectory == "sine" else _reference(robot, trajectory)
    link_counts, motor_counts = (None if bits is None else float(2 ** int(bits)) for bits in (link_bits, motor_bits))
    columns, table = robot._core.simulate(
        duration=float(duration),
        period=float(dt),
        bandwidth=float(bandwidth),
        seed=int(seed),
        link_counts=link_counts,
        motor_counts=motor_counts if robot.elastic else None,
        velocity_std=None if velocity_std is None else float(velocity_std),
        torque_std=None if torque_std is None or not robot.elastic else float(torque_std),
        reference=reference,
    )
    return ArmSimulation(tuple(columns), table, robot)


def _reference(robot: Robot, trajectory) -> tuple[np.ndarray, np.ndarray]:
    """``(t, q_d)`` of a reference file (columns ``t``, ``q_d_<joint>``) or of arrays."""
    if isinstance(trajectory, tuple):
        t, q_d = (np.ascontiguousarray(v, dtype=np.float64) for v in trajectory)
        if t.ndim != 1 or q_d.shape != (t.size, robot.dof):
            raise InputError(
                f"the reference (t, q_d) must have shapes (n,) and (n, {robot.dof}), found {t.shape}, {q_d.shape}"
            )
        return t, q_d
    from .io.measurements import read_measurements

    names = [f"q_d_{joint}" for joint in robot.joint_names]
    log = read_measurements(trajectory, names, (), ())
    return log.t, np.ascontiguousarray(log.z)
