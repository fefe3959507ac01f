"""The side-by-side benchmark on an arm (``fastarm bench --arm``): fastarm's EKF on the elastic
Panda (7 joints, 28 states) against FilterPy's EKF driving the same model through Pinocchio, in
one run on one log.

The same model and map: Spong's reduced elastic-joint model on the Panda's URDF chain (the
fingers locked and merged into the hand, tip ``panda_hand_tcp``), the link accelerations from
Pinocchio's articulated-body algorithm (``pinocchio.aba``) under the spring and damper torque
``τ_J = K (θ − q) + D (θ̇ − q̇)``, the rotors' ``B θ̈ = τ − τ_J − b θ̇``; RK4 over
:meth:`fastarm.robot.Robot.substeps` equal steps with the input held. The same exact Jacobian of
that map: FilterPy takes ``F`` from the user, so the peer carries the tangent ``T = ∂x/∂x₀``
through every RK4 stage with Pinocchio's analytic derivatives (``computeABADerivatives``), the
fastest exact Jacobian Pinocchio offers. The same settings: fastarm's defaults (its EKF's x̂₀,
P₀, Q per step and R, read back from its result). The peer's measurement is the 14 encoders the
log has; fastarm's carries all 35 rows of the model with the 21 absent ones NaN.

Timed: the whole run per step (wall and process CPU time, median of ``repeats``), fastarm as
``fastarm.estimate`` makes it, with the outputs (acceleration, jerk, ...) and their standard
deviations at every row, which the peer does not compute. Needs ``pin`` and ``filterpy`` (the
``bench`` extra).
"""

from __future__ import annotations

import platform
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from fastarm import robot as robots
from fastarm.bench import _time, relative_deviation
from fastarm.estimation import estimate
from fastarm.robot import ArmSimulation, Robot

ROOT = Path(__file__).resolve().parents[2]
PANDA = ROOT / "tests" / "fixtures" / "rigid_body" / "urdf" / "panda.urdf"
TIP = "panda_hand_tcp"
LOCKED = {"panda_finger_joint1": 0.015, "panda_finger_joint2": 0.025}
# Every joint of the benchmark's elastic Panda (the criterion group `arm_step` uses the same).
JOINT = {"stiffness": 3000.0, "damping": 2.0, "rotor_inertia": 0.1}


@dataclass(frozen=True)
class ArmProblem:
    """The benchmark's arm and log."""

    arm: Robot
    log: ArmSimulation

    @property
    def steps(self) -> int:
        return len(self.log.t) - 1


def arm_problem(duration: float = 2.0, seed: int = 1) -> ArmProblem:
    """The elastic Panda and a simulated log (1 kHz, 16-bit link and motor encoders)."""
    table = {name: dict(JOINT) for name in robots.load(PANDA, tip=TIP, locked=LOCKED).joint_names}
    arm = robots.load(PANDA, tip=TIP, locked=LOCKED, elasticity=table)
    return ArmProblem(arm, robots.simulate(arm, duration=duration, seed=seed))


def _fastarm(problem: ArmProblem) -> tuple[Callable[[], np.ndarray], dict]:
    log = problem.log

    def result():
        return estimate(problem.arm, "ekf", t=log.t, z=log.measurements, u=log.inputs, init="first-measurement")

    return lambda: result().state, result().settings


class _PinocchioElasticArm:
    """The elastic arm through Pinocchio: ``f(x)``, and ``Df(x) T`` from its ABA derivatives."""

    def __init__(self, arm: Robot) -> None:
        import pinocchio as pin

        self.pin = pin
        full = pin.buildModelFromUrdf(str(PANDA))
        locked_ids = [full.getJointId(name) for name in LOCKED]
        reference = pin.neutral(full)
        for name, position in LOCKED.items():
            reference[full.joints[full.getJointId(name)].idx_q] = position
        self.model = pin.buildReducedModel(full, locked_ids, reference)
        self.model.gravity.linear = np.array(arm.gravity)
        self.data = self.model.createData()
        elasticity = arm.elasticity
        assert elasticity is not None
        joints = [elasticity[name] for name in arm.joint_names]
        self.n = len(joints)
        self.stiffness = np.array([j["stiffness"] for j in joints])
        self.damping = np.array([j["damping"] for j in joints])
        self.rotor = np.array([j["rotor_inertia"] for j in joints])
        self.friction = np.array([j["viscous_friction"] for j in joints])

    def derivative(self, x: np.ndarray, u: np.ndarray, tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        q, theta, dq, dtheta = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
        torque = self.stiffness * (theta - q) + self.damping * (dtheta - dq)
        self.pin.computeABADerivatives(self.model, self.data, q, dq, torque)
        inverse = np.triu(self.data.Minv) + np.triu(self.data.Minv, 1).T
        rows = tangent.reshape(4, n, -1)
        torque_rate = self.stiffness[:, None] * (rows[1] - rows[0]) + self.damping[:, None] * (rows[3] - rows[2])
        link = self.data.ddq_dq @ rows[0] + self.data.ddq_dv @ rows[2] + inverse @ torque_rate
        motor = -(torque_rate + self.friction[:, None] * rows[3]) / self.rotor[:, None]
        rate = np.concatenate([dq, dtheta, self.data.ddq, (u - torque - self.friction * dtheta) / self.rotor])
        return rate, np.concatenate([rows[2], rows[3], link, motor])

    def step(self, x: np.ndarray, u: np.ndarray, dt: float, substeps: int) -> tuple[np.ndarray, np.ndarray]:
        """RK4 over ``substeps`` steps with the tangent: ``(F(x), ∂F/∂x)``."""
        h = dt / substeps
        tangent = np.eye(x.size)
        for _ in range(substeps):
            k1, t1 = self.derivative(x, u, tangent)
            k2, t2 = self.derivative(x + 0.5 * h * k1, u, tangent + 0.5 * h * t1)
            k3, t3 = self.derivative(x + 0.5 * h * k2, u, tangent + 0.5 * h * t2)
            k4, t4 = self.derivative(x + h * k3, u, tangent + h * t3)
            x = x + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
            tangent = tangent + h / 6.0 * (t1 + 2.0 * (t2 + t3) + t4)
        return x, tangent


def _filterpy(problem: ArmProblem, settings: dict) -> Callable[[], np.ndarray]:
    from filterpy.kalman import ExtendedKalmanFilter

    model = _PinocchioElasticArm(problem.arm)
    log, n = problem.log, model.n
    measured = np.flatnonzero(~np.isnan(log.measurements[0]))
    H = np.zeros((measured.size, 4 * n))
    H[np.arange(measured.size), measured] = 1.0
    R = np.asarray(settings["R"])[np.ix_(measured, measured)]
    period = float(settings["Q_period"])
    steps = np.diff(log.t)
    substeps = [problem.arm.substeps(dt) for dt in steps]

    class RungeKuttaExtendedKalmanFilter(ExtendedKalmanFilter):
        """FilterPy's EKF with the RK4 map as ``predict_x``; ``F`` is set before each predict."""

        image: np.ndarray
        x: np.ndarray  # set by ExtendedKalmanFilter.__init__ (FilterPy has no type information)

        def predict_x(self, u=0):
            self.x = self.image

    def once() -> np.ndarray:
        f = RungeKuttaExtendedKalmanFilter(dim_x=4 * n, dim_z=measured.size)
        f.x, f.P, f.R = np.asarray(settings["x0"], dtype=float).copy(), np.asarray(settings["P0"]).copy(), R
        f.x[measured] = log.measurements[0, measured]  # fastarm's first-measurement initialisation
        means = np.empty((len(log.t), 4 * n))
        for k in range(len(log.t)):
            if k:
                dt = steps[k - 1]
                f.image, f.F = model.step(f.x, log.inputs[k - 1], dt, substeps[k - 1])
                f.Q = np.asarray(settings["Q"]) * (dt / period)
                f.predict()
            f.update(log.measurements[k, measured], lambda x: H, lambda x: x[measured])
            means[k] = f.x
        return means

    return once


def run(repeats: int = 5, duration: float = 2.0, seed: int = 1) -> dict:
    """Times fastarm's EKF and the FilterPy + Pinocchio EKF on one log, and the largest state
    deviation of the peer from fastarm."""
    problem = arm_problem(duration, seed)
    fastarm, settings = _fastarm(problem)
    timings = {
        "fastarm": _time(fastarm, repeats, problem.steps),
        "filterpy_pinocchio": _time(_filterpy(problem, settings), repeats, problem.steps),
    }
    reference = timings["fastarm"].states
    peer = timings["filterpy_pinocchio"]
    return {
        "problem": {
            "robot": "Panda (example-robot-data), fingers locked, tip panda_hand_tcp, elastic",
            "joint": JOINT,
            "steps": problem.steps,
            "sample_period": float(problem.log.t[1] - problem.log.t[0]),
            "substeps": problem.arm.substeps(float(problem.log.t[1] - problem.log.t[0])),
            "seed": seed,
            "filter": "ekf, fastarm's default settings, first-measurement initialisation",
        },
        "method": {
            "per_step": "whole run / steps, median of the repeats, wall time and process CPU time (microseconds)",
            "repeats": repeats,
            "fastarm": "fastarm.estimate, with the outputs and their standard deviations at every row",
            "filterpy_pinocchio": "FilterPy's ExtendedKalmanFilter, F from RK4 with Pinocchio's computeABADerivatives",
        },
        "machine": {
            "platform": platform.platform(),
            "versions": {name: _version(name) for name in ("numpy", "filterpy", "pin", "fastarm")},
        },
        "results": {name: timing.entry() for name, timing in timings.items()},
        "ratio_peer_to_fastarm": peer.us_per_step / timings["fastarm"].us_per_step,
        "agreement": relative_deviation(peer.states, reference),
    }


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def summary(result: dict) -> str:
    """The timings and the agreement, one line each."""
    lines = [f"{'implementation':<22}{'us/step':>12}{'CPU us/step':>13}"]
    for name, entry in result["results"].items():
        lines.append(f"{name:<22}{entry['us_per_step']:>12.1f}{entry['cpu_us_per_step']:>13.1f}")
    lines.append(f"peer / fastarm: {result['ratio_peer_to_fastarm']:.1f}x; deviation {result['agreement']:.1e}")
    return "\n".join(lines)
