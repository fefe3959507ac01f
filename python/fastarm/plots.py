"""Figures (matplotlib, Agg backend: no display needed). Every figure is written atomically."""

from __future__ import annotations

import os

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .fivebar import FiveBarSimulation  # noqa: E402
from .io.atomic import atomic_output  # noqa: E402

__all__ = ["plot_fivebar_simulation", "save_figure"]

_LINK_ROWS = (
    ("q_l", "link angle", "rad"),
    ("dq_l", "link velocity", "rad/s"),
    ("ddq_l", "link acceleration", "rad/s²"),
    ("dddq_l", "link jerk", "rad/s³"),
)


def save_figure(figure, path: str | os.PathLike[str]) -> None:
    """Save a figure as PNG through a temporary file, then close it."""
    with atomic_output(path, "wb") as stream:
        figure.savefig(stream, format="png", dpi=120)
    plt.close(figure)


def plot_fivebar_simulation(simulation: FiveBarSimulation, path: str | os.PathLike[str]) -> None:
    """Link angle, velocity, acceleration and jerk of both joints against time, with the noisy
    measurements of angle and velocity."""
    figure, axes = plt.subplots(len(_LINK_ROWS), 2, figsize=(11, 9), sharex=True, constrained_layout=True)
    measured = {"q_l1": 0, "q_l2": 1, "dq_l1": 2, "dq_l2": 3}
    for row, (prefix, label, unit) in enumerate(_LINK_ROWS):
        for joint in (1, 2):
            axis = axes[row, joint - 1]
            name = f"{prefix}{joint}"
            if name in measured:
                axis.plot(simulation.t, simulation.measurements[:, measured[name]], ".", ms=2, color="0.6", label="measured")
            axis.plot(simulation.t, simulation.true(name), lw=1.2, label="truth")
            axis.set_ylabel(f"{label} {joint} [{unit}]")
            axis.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    figure.suptitle(f"Five-bar flexible-joint robot, simulated truth (seed {simulation.seed})")
    save_figure(figure, path)


_STYLES = {"ekf": ("EKF", "-"), "ukf": ("UKF (augmented)", "-"), "ukf-additive": ("UKF (additive)", "--")}


def plot_estimates(simulation: FiveBarSimulation, runs: dict, quantity: str, title: str, path) -> None:
    """One quantity's estimates against the truth: the paper formulation left, the consistent
    one right, every filter in each."""
    from .fivebar import QUANTITIES

    index = QUANTITIES.index(quantity)
    figure, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True, constrained_layout=True)
    for axis, formulation in zip(axes, ("paper", "consistent")):
        axis.plot(simulation.t, simulation.truth[:, index], color="black", lw=1.6, label="truth")
        for (name, form), result in runs.items():
            if form == formulation:
                label, style = _STYLES[name]
                axis.plot(result.t, result.estimates[:, index], style, lw=0.9, label=label)
        axis.set_title(f"{formulation} formulation")
        axis.set_xlabel("t [s]")
        axis.grid(alpha=0.3)
    axes[0].set_ylabel(quantity)
    axes[1].legend(loc="best", fontsize=8)
    figure.suptitle(title)
    save_figure(figure, path)


def plot_par2_trajectory(trajectory, path, params: dict | None = None) -> None:
    """The pick-and-place reference: the Cartesian path with the robot drawn in a few poses,
    the Cartesian time laws, and the articular references."""
    from .par2 import pose

    t = trajectory["t"]
    figure, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    robot = axes[0, 0]
    robot.plot(trajectory["x"], trajectory["z"], color="black", lw=2, label="platform path")
    moving = np.flatnonzero(np.hypot(trajectory["dx"], trajectory["dz"]) > 0)
    picks = [0, moving[len(moving) // 8] if moving.size else 0, int(np.argmax(trajectory["x"]))]
    for index, colour in zip(picks, ("tab:blue", "tab:orange", "tab:green")):
        a1, b1, a2, b2, p = pose(trajectory["q1"][index], trajectory["q2"][index], params)
        for chain in ((a1, b1, p), (a2, b2, p)):
            xs, zs = zip(*chain)
            robot.plot(xs, zs, "-o", color=colour, ms=4, lw=1.5)
        robot.plot([], [], color=colour, label=f"t = {t[index]:.3f} s")
    robot.plot([-0.15, 0.15], [0, 0], color="0.3", lw=4)
    robot.set_aspect("equal")
    robot.set_xlabel("x [m]")
    robot.set_ylabel("z [m]")
    robot.set_title("Cartesian path and robot poses")
    robot.legend(fontsize=8, loc="upper right")
    speed = np.hypot(trajectory["dx"], trajectory["dz"])
    acceleration = np.hypot(trajectory["ddx"], trajectory["ddz"]) / 9.81
    axes[0, 1].plot(t, trajectory["x"], label="x [m]")
    axes[0, 1].plot(t, speed / 10, label="|v| / 10 [m/s]")
    axes[0, 1].plot(t, acceleration / 20, label="|a| / 20 [G]")
    axes[0, 1].set_title("Cartesian time law (normalised: 1 = 10 m/s, 20 G)")
    axes[1, 0].plot(t, np.degrees(trajectory["q1"]), label="q1")
    axes[1, 0].plot(t, np.degrees(trajectory["q2"]), label="q2")
    axes[1, 0].set_ylabel("joint angle [deg]")
    axes[1, 0].set_title("Articular references q_d")
    axes[1, 1].plot(t, trajectory["dq1"], label="dq1 [rad/s]")
    axes[1, 1].plot(t, trajectory["dq2"], label="dq2 [rad/s]")
    axes[1, 1].plot(t, trajectory["ddq1"] / 30, label="ddq1 / 30 [rad/s²]", lw=0.8)
    axes[1, 1].plot(t, trajectory["ddq2"] / 30, label="ddq2 / 30 [rad/s²]", lw=0.8)
    axes[1, 1].set_title("Articular velocity and acceleration references")
    for axis in (axes[0, 1], axes[1, 0], axes[1, 1]):
        axis.set_xlabel("t [s]")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    report = trajectory.report
    figure.suptitle(
        f"PAR2 pick-and-place (Table I): move {report['move_duration'] * 1000:.1f} ms "
        f"(minimum {report['minimum_move_duration'] * 1000:.1f} ms), cond(J) "
        f"{report['min_condition_number']:.2f}-{report['max_condition_number']:.2f}, "
        f"reach margin {report['reach_margin']:.3f} m"
    )
    save_figure(figure, path)
