"""Identification of model parameters from logs, with confidence intervals (see
docs/identification.md). The core (``crates/fastarm-core/src/identify/``) does the numerics;
this module reads logs, packs results, writes parameter files and validates a model on a
second log.

Five-bar: per joint the link inertia ``d``, the gravity moment ``c``, the stiffness ``K``, the
motor inertia ``J`` and the motor friction ``B``, from the link encoders (``q_l1, q_l2``), the
motor encoders if there are any (``q_m1, q_m2``: the two-encoder form, else the link-only
form) and the torques (``u1, u2``, each held from its sample to the next).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _core, fivebar
from .errors import DataError, InputError
from .parameter_sources import ParameterSource

__all__ = [
    "DEFAULT_METHOD",
    "LOG_SETTINGS",
    "METHODS",
    "PAR2_COMBINATIONS",
    "PARAMETERS",
    "SENSOR_SETS",
    "Identification",
    "identify",
    "predict_torque",
    "read_fivebar_log",
    "par2_combinations",
    "read_par2_log",
    "reference_values",
    "study",
    "validate",
    "write_params",
]

METHODS: tuple[str, ...] = tuple(_core.identification_methods())
"""``ls`` (ordinary least squares), ``wls`` (weighted per equation), ``iv`` (instrumental
variables: the equations' regressors 3/f_c s earlier), ``output-error`` (five-bar, two-encoder form only:
the ``wls`` fit refined by simulating the joint model against the log, window by window)."""
DEFAULT_METHOD = "wls"
"""The most accurate on closed-loop logs in the coverage study of docs/identification.md."""
SENSOR_SETS: tuple[str, ...] = tuple(_core.identification_sensor_sets())
"""``two-encoder`` (link and motor encoders and the torques) and ``link-only`` (link encoders and
the torques, the paper's sensors: the 4th-order equation in the link angle, by nonlinear least
squares in the parameters)."""
PARAMETERS: tuple[str, ...] = ("d", "c", "K", "J", "B")
"""The five-bar's, per joint, in this order."""
PAR2_COMBINATIONS: tuple[str, ...] = ("I", "m_p", "A", "f_v", "f_d")
"""PAR2's identifiable combinations: joint inertia ``I = r² J_rotor + M1 L²/3 + L² M2/2``, carried
mass ``m_p = M_p + M2``, arms' gravity moment ``A = (g/2)(M1 + M2) L``, viscous and dry friction."""
PAR2_NAMED = ("J_rotor", "M1", "M_p", "f_v", "f_d")
"""The named PAR2 parameters an identification sets (M2 is not separable: taken as given)."""
_FILE_NAMES = {"d": ("d11", "d22"), "c": ("c1", "c2"), "K": ("K1", "K2"), "J": ("J1", "J2"), "B": ("B1", "B2")}


@dataclass(frozen=True)
class Identification:
    """An identification's result.

    Attributes
    ----------
    model: ``"fivebar"`` or ``"par2"``.
    sensors: the sensor set used (see :data:`SENSOR_SETS`; ``"encoders"`` for PAR2).
    method: the method (see :data:`METHODS`).
    parameters: five-bar: ``{"joint1": {"d": {"value", "std", "rel_std_pct"}, ...}, "joint2": ...}``;
        PAR2: ``{"I": {"value", "std", "rel_std_pct"}, ...}`` for :data:`PAR2_COMBINATIONS`.
    filter: ``cutoff_hz``, ``order`` (of the Butterworth filter, applied forward and backward),
        ``decimation`` (samples per kept equation).
    period: the log's sampling period (s).
    joints: per joint (PAR2: one fit for both) ``condition_number``, ``covariance`` (5 × 5, in
        the parameters' order) and ``equations`` (``name``, ``rows``, ``residual_rms``,
        ``observation_rms``, ``scale``, ``whiteness`` with the Ljung–Box ``p_value`` and
        ``lag_one``).
    source: the log's path, if it came from a file.
    named: PAR2: the named parameters that give the combinations (M2 as given).
    """

    model: str
    sensors: str
    method: str
    parameters: dict[str, Any]
    filter: dict[str, float]
    period: float
    joints: list[dict[str, Any]] = field(repr=False)
    source: str | None = None
    named: dict[str, float] | None = None

    def values(self) -> np.ndarray:
        """(2, 5): the values per joint in :data:`PARAMETERS` order."""
        return np.array([[self.parameters[f"joint{i + 1}"][p]["value"] for p in PARAMETERS] for i in range(2)])

    def params(self) -> dict[str, float]:
        """The identified values under the parameter names every ``--params`` accepts
        (five-bar: ``d11, d22, c1, c2, K1, K2, J1, J2, B1, B2``; PAR2: ``J_rotor, M1, M_p, f_v,
        f_d``, with M2 as given)."""
        if self.named is not None:
            return dict(self.named)
        return {_FILE_NAMES[p][i]: self.parameters[f"joint{i + 1}"][p]["value"] for p in PARAMETERS for i in range(2)}

    def model_params(self, known: ParameterSource = None) -> dict[str, float]:
        """The identified model's parameters: :meth:`params` with what the identification takes
        as known from ``known`` (default: the paper's): the gravity g for the five-bar (whose
        identified d and c stand in for the link data), every other parameter for PAR2."""
        if self.model == "par2":
            from . import par2

            return {**par2.parameters(known), **self.params()}
        return {**self.params(), "g": fivebar.parameters(known)["g"]}

    def json(self) -> dict[str, Any]:
        """A JSON-ready summary: the parameters, the residual RMS, condition number and
        whiteness per joint and equation, the method and the filter."""
        joints = {}
        names = ["fit"] if self.model == "par2" else [f"joint{i + 1}" for i in range(len(self.joints))]
        for name, joint in zip(names, self.joints, strict=True):
            joints[name] = {
                "condition_number": joint["condition_number"],
                "equations": {
                    e["name"]: {
                        "rows": e["rows"],
                        "residual_rms": e["residual_rms"],
                        "observation_rms": e["observation_rms"],
                        "whiteness_p_value": _finite(e["whiteness"]["p_value"]),
                        "lag_one_autocorrelation": e["whiteness"]["lag_one"],
                    }
                    for e in joint["equations"]
                },
            }
        if self.model == "par2":
            fit = joints["fit"]
            residual_rms: dict[str, Any] = {e: v["residual_rms"] for e, v in fit["equations"].items()}
            condition: Any = fit["condition_number"]
        else:
            residual_rms = {
                name: {e: v["residual_rms"] for e, v in joint["equations"].items()} for name, joint in joints.items()
            }
            condition = {name: joint["condition_number"] for name, joint in joints.items()}
        return {
            "model": self.model,
            "log": self.source,
            "sensors": self.sensors,
            "method": self.method,
            "filter": self.filter,
            "period_s": self.period,
            "parameters": self.parameters,
            "residual_rms": residual_rms,
            "condition_number": condition,
            "fit": joints,
            **({"named_parameters": self.named} if self.named is not None else {}),
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def read_fivebar_log(
    log: str | os.PathLike[str],
    *,
    topic: str | None = None,
    joints: Sequence[str] | None = None,
    motor_joints: Sequence[str] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Read a five-bar log for identification: ``(t, link (n, 2), motor (n, 2) or None, torque
    (n, 2))``. The motor angles are the columns ``q_m1, q_m2`` when present; in a ROS 2 bag,
    the positions of ``motor_joints``, whose efforts are then the torques.

    Raises :class:`fastarm.DataError` for a log without torques (``u1, u2``) or with only one
    motor column, and every error of :func:`fastarm.io.logs.read_log`.
    """
    from .io.logs import read_log

    measurements = read_log(log, topic=topic, joints=joints, motor_joints=motor_joints)
    if measurements.u is None:
        raise DataError(f"{log}: no torque columns u1, u2; identification needs the torques applied")
    present = [name for name in fivebar.MOTOR_COLUMNS if name in measurements.extra]
    if len(present) == 1:
        raise DataError(f"{log}: has {present[0]} but not the other motor column of {', '.join(fivebar.MOTOR_COLUMNS)}")
    motor = np.column_stack([measurements.extra[n] for n in fivebar.MOTOR_COLUMNS]) if present else None
    return measurements.t, np.ascontiguousarray(measurements.z[:, :2]), motor, np.ascontiguousarray(measurements.u)


def identify(
    model: str,
    log: str
    | os.PathLike[str]
    | tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]
    | tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    sensors: str | None = None,
    method: str = DEFAULT_METHOD,
    cutoff: float | None = None,
    params: ParameterSource = None,
    topic: str | None = None,
    joints: Sequence[str] | None = None,
    motor_joints: Sequence[str] | None = None,
) -> Identification:
    """Identify a robot's parameters from a log.

    Parameters
    ----------
    model: ``"fivebar"`` or ``"par2"``.
    log: a log file (CSV, Parquet or ROS 2 bag, as ``fastarm estimate`` reads them; PAR2: CSV or
        Parquet of ``t, q1, q2, tau1, tau2`` as ``fastarm simulate par2`` writes), or the arrays
        ``(t, link, motor, torque)`` of :func:`read_fivebar_log` (PAR2: ``(t, angles, torque)``).
    sensors: one of :data:`SENSOR_SETS`; default: ``two-encoder`` when the log has motor
        encoder columns, else ``link-only``.
    method: one of :data:`METHODS`.
    cutoff: the derivative filter's cut-off (Hz); None for the rule of docs/identification.md
        (twice the highest frequency at which the encoders' angles stand 20 dB above their
        noise floor).
    params: the known parameters (the gravity g), as for :func:`fastarm.fivebar.parameters`.
    topic, joints, motor_joints: for a ROS 2 bag, as for :func:`fastarm.io.logs.read_log`.

    Raises :class:`fastarm.InputError` for an unknown model, sensor set or method,
    :class:`fastarm.DataError` for a log that lacks what the sensor set needs, and the core's
    errors for data the identification cannot use (it names the reason).
    """
    if model not in ("fivebar", "par2"):
        raise InputError(f"unknown model {model!r} for identification; known: fivebar, par2")
    if method not in METHODS:
        raise InputError(f"unknown identification method {method!r}; known: {', '.join(METHODS)}")
    if model == "par2":
        return _identify_par2(log, method, cutoff, params)
    source = None if isinstance(log, tuple) else os.fspath(log)
    if isinstance(log, tuple) and len(log) != 4:
        raise InputError("a five-bar log as arrays is (t, link, motor or None, torque)")
    t, link, motor, torque = (
        log if isinstance(log, tuple) else read_fivebar_log(log, topic=topic, joints=joints, motor_joints=motor_joints)
    )
    chosen = sensors if sensors is not None else ("two-encoder" if motor is not None else "link-only")
    if chosen not in SENSOR_SETS:
        raise InputError(f"unknown sensor set {chosen!r}; known: {', '.join(SENSOR_SETS)}")
    if motor is None and chosen == "two-encoder":
        raise DataError(
            f"{source or 'the log'}: no motor encoder columns {', '.join(fivebar.MOTOR_COLUMNS)}; the two-encoder "
            "identification needs them (record with fastarm control fivebar --motor-encoders, or use --sensors "
            "link-only)"
        )
    gravity = fivebar.parameters(params)["g"]
    used_motor = motor if chosen == "two-encoder" else None
    out = _core.fivebar_identify(*_arrays(t, link, used_motor, torque), chosen, method, cutoff, gravity)
    parameters = {}
    for i, joint in enumerate(out["joints"]):
        parameters[f"joint{i + 1}"] = {
            name: {
                "value": joint["values"][name],
                "std": joint["std"][name],
                "rel_std_pct": 100.0 * joint["std"][name] / abs(joint["values"][name])
                if joint["values"][name] != 0
                else math.inf,
            }
            for name in PARAMETERS
        }
    return Identification(
        model=model,
        sensors=chosen,
        method=out["method"],
        parameters=parameters,
        filter={"cutoff_hz": out["cutoff_hz"], "order": out["filter_order"], "decimation": out["decimation"]},
        period=out["period"],
        joints=out["joints"],
        source=source,
    )


def par2_combinations(params: ParameterSource = None) -> dict[str, float]:
    """The identifiable combinations :data:`PAR2_COMBINATIONS` of the PAR2 plant ``params`` (as
    for :func:`fastarm.par2.parameters`): what an identification of its logs should find."""
    from . import par2

    return _core.par2_combinations(par2.parameters(params))


def read_par2_log(log: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a PAR2 log (CSV or Parquet with ``t, q1, q2, tau1, tau2``): ``(t, angles (n, 2),
    torque (n, 2))``. Raises :class:`fastarm.DataError` naming the file and the problem."""
    from .io.logs import log_format
    from .io.measurements import read_measurements
    from .io.parquet import read_parquet

    kind = log_format(log)
    if kind == "bag":
        raise DataError(f"{log}: PAR2 logs are CSV or Parquet files of t, q1, q2, tau1, tau2")
    reader = read_parquet if kind == "parquet" else read_measurements
    table = reader(log, ("q1", "q2", "tau1", "tau2"), (), optional_columns=())
    return table.t, np.ascontiguousarray(table.z[:, :2]), np.ascontiguousarray(table.z[:, 2:])


def _par2_arrays(log: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if isinstance(log, tuple) and len(log) != 3:
        raise InputError("a PAR2 log as arrays is (t, angles, torque)")
    t, angles, torque = log if isinstance(log, tuple) else read_par2_log(log)
    return _contiguous(t), _contiguous(angles), _contiguous(torque)


def _contiguous(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _identify_par2(log: Any, method: str, cutoff: float | None, params: ParameterSource) -> Identification:
    from . import par2

    source = None if isinstance(log, tuple) else os.fspath(log)
    t, angles, torque = _par2_arrays(log)
    out = _core.par2_identify(t, angles, torque, method, cutoff, par2.parameters(params))
    parameters = {
        name: {
            "value": out["values"][name],
            "std": out["std"][name],
            "rel_std_pct": 100.0 * out["std"][name] / abs(out["values"][name]) if out["values"][name] else math.inf,
        }
        for name in PAR2_COMBINATIONS
    }
    return Identification(
        model="par2",
        sensors="encoders",
        method=out["method"],
        parameters=parameters,
        filter={"cutoff_hz": out["cutoff_hz"], "order": out["filter_order"], "decimation": out["decimation"]},
        period=out["period"],
        joints=[out],
        source=source,
        named={name: out["parameters"][name] for name in PAR2_NAMED},
    )


def _arrays(
    t: np.ndarray, link: np.ndarray, motor: np.ndarray | None, torque: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    return _contiguous(t), _contiguous(link), None if motor is None else _contiguous(motor), _contiguous(torque)


def predict_torque(
    log: str
    | os.PathLike[str]
    | tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]
    | tuple[np.ndarray, np.ndarray, np.ndarray],
    params: ParameterSource = None,
    *,
    model: str = "fivebar",
    cutoff: float | None = None,
    topic: str | None = None,
    joints: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The torques of a log as the model predicts them from its encoders with the parameters
    ``params`` (as for :func:`fastarm.fivebar.parameters`, or :func:`fastarm.par2.parameters`
    with ``model="par2"``; :meth:`Identification.params` gives an identification's), both
    filtered as in the identification. Five-bar: the motor equation ``K (θ − q) + J θ̈ + B θ̇``
    when the log has motor angles, else the link-only form's equation in the link angle; PAR2:
    the inverse model in the combinations :data:`PAR2_COMBINATIONS`, NaN in both series where
    the identification leaves an equation out (near a velocity reversal). Returns ``t`` (half
    samples), ``measured`` and ``predicted`` (m, 2) and ``normalised_rms_error`` per joint (RMS
    of the difference over the RMS of the torque)."""
    if model == "par2":
        from . import par2

        t, angles, torque = _par2_arrays(log)
        known = par2.parameters(params)
        values = np.array([_core.par2_combinations(known)[name] for name in PAR2_COMBINATIONS])
        return _core.par2_predict_torque(t, angles, torque, values, cutoff, known)
    if model != "fivebar":
        raise InputError(f"unknown model {model!r} for identification; known: fivebar, par2")
    if isinstance(log, tuple) and len(log) != 4:
        raise InputError("a five-bar log as arrays is (t, link, motor or None, torque)")
    arrays: Any = log if isinstance(log, tuple) else read_fivebar_log(log, topic=topic, joints=joints)
    t, link, motor, torque = arrays
    resolved = fivebar.parameters(params)
    constants = fivebar.constants(resolved)
    values = np.array(
        [
            [constants[f"d{i}{i}"], constants[f"c{i}"], resolved[f"K{i}"], resolved[f"J{i}"], resolved[f"B{i}"]]
            for i in (1, 2)
        ]
    )
    return _core.fivebar_predict_torque(*_arrays(t, link, motor, torque), values, cutoff, resolved["g"])


def reference_values(model: str, params: ParameterSource = None) -> dict[str, Any]:
    """What an identification of a log of the robot ``params`` (default: the paper's) should
    find, nested as :attr:`Identification.parameters` but with the values alone: five-bar
    ``{"joint1": {"d": d11, "c": c1, "K": K1, "J": J1, "B": B1}, "joint2": ...}``, PAR2
    ``{"I": ..., "m_p": ..., ...}``."""
    if model == "par2":
        return par2_combinations(params)
    resolved = fivebar.parameters(params)
    given = fivebar.constants(resolved) | resolved
    return {f"joint{i + 1}": {p: given[_FILE_NAMES[p][i]] for p in PARAMETERS} for i in range(2)}


def validate(
    result: Identification,
    log: str | os.PathLike[str],
    *,
    params: ParameterSource = None,
    topic: str | None = None,
    joints: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Predict the torques of a second log with the identified model and with the parameters
    ``params`` (default: the paper's; they also give what the identification takes as known),
    and return their normalised RMS errors per joint: ``{"log", "identified": [e1, e2],
    "default": [e1, e2]}``."""
    arrays: Any = read_par2_log(log) if result.model == "par2" else read_fivebar_log(log, topic=topic, joints=joints)
    identified = predict_torque(arrays, result.model_params(params), model=result.model)
    default = predict_torque(arrays, params, model=result.model)
    return {
        "log": os.fspath(log),
        "identified": list(identified["normalised_rms_error"]),
        "default": list(default["normalised_rms_error"]),
    }


def write_params(path: str | os.PathLike[str], result: Identification) -> None:
    """Write the identified values as a TOML parameter file that every ``--params`` accepts,
    atomically; each value's standard deviation in a comment."""
    from .io.atomic import atomic_output

    lines = [
        f"# Identified by fastarm {_core.__version__} ({result.method}, {result.sensors}) from "
        f"{result.source or 'arrays'}",
    ]
    if result.model == "par2":
        lines.append("# The identified combinations with M2 as given (M2 cannot be told apart):")
        lines += [f"#   {name} = {e['value']!r} ± {e['std']:.3g} (1σ)" for name, e in result.parameters.items()]
        lines += [f"{name} = {value!r}" for name, value in result.params().items()]
        with atomic_output(Path(path)) as stream:
            stream.write("\n".join(lines) + "\n")
        return
    lines.append("# d11, d22, c1, c2 stand in for the link data of Table 1 (m, l, lc, I): do not give both.")
    for p in PARAMETERS:
        for i in range(2):
            entry = result.parameters[f"joint{i + 1}"][p]
            lines.append(f"{_FILE_NAMES[p][i]} = {entry['value']!r}  # ± {entry['std']:.3g} (1σ)")
    with atomic_output(Path(path)) as stream:
        stream.write("\n".join(lines) + "\n")


LOG_SETTINGS: dict[str, Any] = {
    "encoder_bits": 16,
    "motor_encoders": True,
    "velocity_noise": None,
    "torque_noise": 0.01,
}
"""The identification logs' sensors: 16-bit link and motor encoders, no velocity sensor, white
torque noise of 1 % of the reference's RMS torque on the plant (not in the log)."""


def study(
    runs: int = 100,
    methods: Sequence[str] = METHODS,
    *,
    sensors: str = "two-encoder",
    cutoff: float | None = None,
    params: ParameterSource = None,
    **settings: Any,
) -> list[dict[str, Any]]:
    """Accuracy and coverage of every method over ``runs`` seeded closed-loop logs: the motor PD
    tracking the default excitation (:func:`fastarm.fivebar_control.excitation` for the robot
    ``params``) with :data:`LOG_SETTINGS`, run r with the sensor seed ``1 + r``, identified from
    the ``sensors`` (one of :data:`SENSOR_SETS`); ``settings`` override those of
    :func:`fastarm.fivebar_control.run`.

    Returns per method: ``method``, ``cutoff_hz`` (the first log's), ``joints`` (per joint, per
    parameter: ``coverage`` of the 95 % intervals, ``max_error_pct``, ``rms_error_pct``,
    ``mean_rel_std_pct``) and ``whiteness_p_median`` (per joint, link and motor equation).
    """
    from . import fivebar_control

    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise InputError(f"unknown identification method(s) {', '.join(unknown)}; known: {', '.join(METHODS)}")
    parameters = fivebar.parameters(params)
    excitation = fivebar_control.excitation(params=parameters)
    resolved = fivebar_control._resolved({"trajectory": (excitation.t, excitation.q_d), **LOG_SETTINGS, **settings})
    if sensors not in SENSOR_SETS:
        raise InputError(f"unknown sensor set {sensors!r}; known: {', '.join(SENSOR_SETS)}")
    return _core.fivebar_identification_study(resolved, sensors, list(methods), runs, cutoff, parameters)
