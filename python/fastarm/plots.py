"""Figures (matplotlib, Agg backend: no display needed). Every figure is written atomically."""

from __future__ import annotations

import os

import matplotlib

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
