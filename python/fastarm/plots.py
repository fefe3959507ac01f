"""Figures (matplotlib, Agg backend: no display needed). Every figure is written atomically."""

from __future__ import annotations

import os
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .estimation import FILTERS  # noqa: E402
from .fivebar import FiveBarSimulation  # noqa: E402
from .io.atomic import atomic_output  # noqa: E402

__all__ = ["plot_arm_simulation", "plot_fivebar_simulation", "save_figure"]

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
                axis.plot(
                    simulation.t, simulation.measurements[:, measured[name]], ".", ms=2, color="0.6", label="measured"
                )
            axis.plot(simulation.t, simulation.true(name), lw=1.2, label="truth")
            axis.set_ylabel(f"{label} {joint} [{unit}]")
            axis.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    figure.suptitle(f"Five-bar flexible-joint robot, simulated truth (seed {simulation.seed})")
    save_figure(figure, path)


_LINE_STYLES = ("-", "-", "--", "-.", ":")
"""Line style of each filter, in the registry's order (:data:`fastarm.estimation.FILTERS`)."""


def plot_estimates(simulation: FiveBarSimulation, runs: dict, quantity: str, title: str, path) -> None:
    """One quantity's estimates against the truth: the paper formulation left, the consistent
    one right, every filter in each."""
    from .fivebar import QUANTITIES

    index = QUANTITIES.index(quantity)
    figure, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True, constrained_layout=True)
    for axis, formulation in zip(axes, ("paper", "consistent"), strict=True):
        axis.plot(simulation.t, simulation.truth[:, index], color="black", lw=1.6, label="truth")
        for (name, form), result in runs.items():
            if form == formulation:
                style = _LINE_STYLES[FILTERS.index(name) % len(_LINE_STYLES)]
                axis.plot(result.t, result.estimates[:, index], style, lw=0.9, label=name)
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
    for index, colour in zip(picks, ("tab:blue", "tab:orange", "tab:green"), strict=True):
        a1, b1, a2, b2, p = pose(trajectory["q1"][index], trajectory["q2"][index], params)
        for chain in ((a1, b1, p), (a2, b2, p)):
            xs, zs = zip(*chain, strict=True)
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


_CONTROLLER_STYLE = {
    "pd": ("PD", "tab:red"),
    "dm": ("DM (project)", "tab:blue"),
    "dm_table2": ("DM (Table II)", "tab:gray"),
}


def _shade_stops(axis, arrivals, window=0.05) -> None:
    for arrival in arrivals:
        axis.axvspan(arrival, arrival + window, color="tab:green", alpha=0.12, lw=0)


def plot_par2_tracking(runs: dict, path) -> None:
    """Paper Fig. 5: articular references q_d and the tracked q of PD and DM, both joints."""
    figure, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True, constrained_layout=True)
    for joint, axis in enumerate(axes):
        reference = runs["pd"]
        axis.plot(reference["t"], np.degrees(reference["q_d"][:, joint]), color="black", lw=2, label="q_d")
        for name in ("pd", "dm"):
            label, colour = _CONTROLLER_STYLE[name]
            axis.plot(runs[name]["t"], np.degrees(runs[name]["q"][:, joint]), color=colour, lw=1, label=f"q, {label}")
        axis.set_ylabel(f"q{joint + 1} [deg]")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("t [s]")
    figure.suptitle("PAR2: articular references and tracking (20 G pick-and-place)")
    save_figure(figure, path)


def plot_par2_errors(runs: dict, path) -> None:
    """Paper Fig. 6: tracking errors q_d − q in degrees, stop windows shaded."""
    figure, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True, constrained_layout=True)
    for joint, axis in enumerate(axes):
        for name in ("pd", "dm_table2", "dm"):
            label, colour = _CONTROLLER_STYLE[name]
            error = np.degrees(runs[name]["q_d"][:, joint] - runs[name]["q"][:, joint])
            axis.plot(runs[name]["t"], error, color=colour, lw=1, label=label)
        _shade_stops(axis, runs["pd"].arrival_times)
        axis.set_ylabel(f"error joint {joint + 1} [deg]")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("t [s]  (shaded: the 50 ms after each arrival)")
    figure.suptitle("PAR2: tracking errors")
    save_figure(figure, path)


def plot_par2_torques(runs: dict, path) -> None:
    """Paper Fig. 7: applied (saturated) torques; DM with Table II's values on its own axis."""
    figure, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True, constrained_layout=True)
    for joint in range(2):
        for name in ("pd", "dm"):
            label, colour = _CONTROLLER_STYLE[name]
            axes[joint, 0].plot(runs[name]["t"], runs[name]["tau"][:, joint], color=colour, lw=1, label=label)
        label, colour = _CONTROLLER_STYLE["dm_table2"]
        axes[joint, 1].plot(
            runs["dm_table2"]["t"], runs["dm_table2"]["tau"][:, joint], color=colour, lw=0.6, label=label
        )
        for axis in axes[joint]:
            axis.set_ylabel(f"τ{joint + 1} [N·m]")
            axis.grid(alpha=0.3)
            axis.legend(fontsize=8, loc="best")
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    figure.suptitle("PAR2: control torques (right: Table II's γ and M_θ chatter)")
    save_figure(figure, path)


def plot_par2_admissibility(runs: dict, path) -> None:
    """Paper Figs. 8-9: |τ| against |q̇| of each joint inside the motor's admissible region."""
    from .control import envelope

    peak, max_speed, corner = envelope()
    figure, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for axis, name in zip(axes, ("pd", "dm"), strict=True):
        label, colour = _CONTROLLER_STYLE[name]
        for joint, marker in ((0, "."), (1, "x")):
            axis.plot(
                np.abs(runs[name]["dq"][:, joint]),
                np.abs(runs[name]["tau"][:, joint]),
                marker,
                ms=2,
                color=colour,
                alpha=0.5,
                label=f"joint {joint + 1}",
            )
        axis.fill_between(
            [0, corner, max_speed], [peak, peak, 0], color="tab:green", alpha=0.08, label="admissible region"
        )
        axis.set_xlim(0, max_speed * 1.05)
        axis.set_yscale("symlog", linthresh=1.0)
        axis.set_ylim(0, 1.5 * peak)
        axis.set_xlabel("|q̇| [rad/s]")
        axis.set_ylabel("|τ| [N·m]")
        axis.set_title(f"{label}: admissible = {runs[name].metrics['admissible']}")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8, loc="upper right")
    figure.suptitle(f"Motor envelope: {peak:.0f} N·m up to {corner:.1f} rad/s, zero at {max_speed:.1f} rad/s")
    save_figure(figure, path)


def plot_par2_study(study: dict, path) -> None:
    """The γ / M_θ study: DM's improvement over PD per grid point, chattering points hatched,
    the project's choice and Table II's values marked."""
    gains, bounds = list(study["gains"]), list(study["bounds"])
    figure, axes = plt.subplots(1, 2, figsize=(13, 4.8), constrained_layout=True)
    limit = 2.0 * study["baseline"]["mean_torque_increment"]
    for axis, key, title in zip(
        axes, ("peak_to_peak_pct", "stop_peak_to_peak_pct"), ("overall", "stop points"), strict=True
    ):
        grid = np.full((len(bounds), len(gains)), np.nan)
        chatter = np.zeros_like(grid, dtype=bool)
        for point in study["points"]:
            i, j = bounds.index(point["parameter_bound"]), gains.index(point["adaptation_gain"])
            grid[i, j] = point[key]
            chatter[i, j] = point["mean_torque_increment"] > limit or not point["admissible"]
        image = axis.imshow(grid, origin="lower", cmap="viridis", aspect="auto", vmin=0, vmax=100)
        for i, j in zip(*np.nonzero(chatter), strict=True):
            axis.text(j, i, "×", ha="center", va="center", color="white", fontsize=11)
        for i in range(len(bounds)):
            for j in range(len(gains)):
                if not chatter[i, j]:
                    axis.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", color="white", fontsize=7)
        if study["selected"]:
            g, m = study["selected"]
            axis.add_patch(
                plt.Rectangle((gains.index(g) - 0.5, bounds.index(m) - 0.5), 1, 1, fill=False, ec="red", lw=2)
            )
        axis.add_patch(
            plt.Rectangle((len(gains) - 1.5, len(bounds) - 1.5), 1, 1, fill=False, ec="orange", lw=2, ls="--")
        )
        axis.set_xticks(range(len(gains)), [f"{g:g}" for g in gains], rotation=45)
        axis.set_yticks(range(len(bounds)), [f"{b:g}" for b in bounds])
        axis.set_xlabel("adaptation gain γ")
        axis.set_ylabel("bound M_θ")
        axis.set_title(f"DM improvement over PD, {title} [%]")
        figure.colorbar(image, ax=axis)
    figure.suptitle("γ / M_θ study (×: chatters or inadmissible; red: project default; orange dashed: Table II)")
    save_figure(figure, path)


def plot_fivebar_control(result, path) -> None:
    """A five-bar tracking run: the link error, the torque, and the estimated against the true
    link acceleration and jerk, per joint."""
    figure, axes = plt.subplots(4, 2, figsize=(12, 10), sharex=True, constrained_layout=True)
    t = result.t
    rows = [
        ("link error [mrad]", 1e3 * result.error, None),
        ("torque [N m]", result.torque, None),
        ("link acceleration [rad/s²]", result.estimate[:, 8:10], result.true_derivatives[:, 0:2]),
        ("link jerk [rad/s³]", result.estimate[:, 10:12], result.true_derivatives[:, 2:4]),
    ]
    for row, (label, values, truth) in enumerate(rows):
        for joint in range(2):
            axis = axes[row, joint]
            if truth is not None:
                axis.plot(t, truth[:, joint], color="black", lw=1.4, label="true")
            axis.plot(t, values[:, joint], lw=0.8, label="estimated" if truth is not None else None)
            axis.set_ylabel(label)
            axis.grid(alpha=0.3)
            if row == 0:
                axis.set_title(f"joint {joint + 1}")
            if truth is not None and joint == 1:
                axis.legend(loc="upper right", fontsize=8)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    settings = result.settings
    figure.suptitle(f"five-bar: {settings['controller']} with {settings['states']} states")
    save_figure(figure, path)


def plot_derivative_benchmark(cells: list[dict], path) -> None:
    """The open-loop derivative benchmark: each source's relative RMS error of link velocity,
    acceleration and jerk against the encoder resolution, one row per trajectory, one line style
    per rate. ``cells``: dicts with ``trajectory``, ``rate_hz``, ``encoder_bits``, ``states`` and
    the per-quantity entries of :func:`fastarm.fivebar_control.derivative_benchmark`."""
    trajectories = sorted({c["trajectory"] for c in cells}, key=[c["trajectory"] for c in cells].index)
    rates = sorted({c["rate_hz"] for c in cells})
    sources = sorted({c["states"] for c in cells}, key=[c["states"] for c in cells].index)
    styles = dict(zip(rates, ("--", "-", ":", "-."), strict=False))
    colours = {s: f"C{i}" for i, s in enumerate(sources)}
    # Sources that agree closely (the EKF and the UKF) stay apart by their markers.
    markers = dict(zip(sources, ("o", "x", "s", "^", "v", "d"), strict=False))
    quantities = ("velocity", "acceleration", "jerk")
    figure, axes = plt.subplots(
        len(trajectories), 3, figsize=(14, 4.2 * len(trajectories)), squeeze=False, constrained_layout=True
    )
    for row, trajectory in enumerate(trajectories):
        for column, quantity in enumerate(quantities):
            axis = axes[row, column]
            for source in sources:
                for rate in rates:
                    line = sorted(
                        (c["encoder_bits"], c[quantity]["relative_rms_error"])
                        for c in cells
                        if (c["trajectory"], c["states"], c["rate_hz"]) == (trajectory, source, rate) and quantity in c
                    )
                    if line:
                        bits, errors = zip(*line, strict=True)
                        axis.plot(
                            bits, errors, styles[rate], color=colours[source], marker=markers[source], ms=5, mfc="none"
                        )
            axis.axhline(1.0, color="grey", lw=0.8)
            axis.set_yscale("log")
            axis.set_title(f"{trajectory}: link {quantity}")
            axis.set_xlabel("encoder bits")
            axis.set_ylabel("RMS error / RMS of the truth")
            axis.grid(alpha=0.3, which="both")
    handles = [plt.Line2D([], [], color=colours[s], marker=markers[s], mfc="none", label=s) for s in sources]
    handles += [plt.Line2D([], [], color="black", ls=styles[r], label=f"{r / 1000:g} kHz") for r in rates]
    figure.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=9)
    figure.suptitle("Open-loop derivative benchmark: every source on the same sensor data (grey: error = signal)")
    save_figure(figure, path)


def plot_fivebar_excitation(excitation, path) -> None:
    """An identification excitation: the link angles against time, and the amplitude spectrum of
    each joint's link acceleration with the joints' resonances marked."""
    figure, axes = plt.subplots(2, 1, figsize=(11, 7), constrained_layout=True)
    t, q = excitation.t, excitation.q_d
    for joint in range(2):
        axes[0].plot(t, q[:, joint], lw=0.9, label=f"q_d{joint + 1}")
        acceleration = np.gradient(np.gradient(q[:, joint], t), t)
        spectrum = np.abs(np.fft.rfft(acceleration)) * 2 / len(t)
        frequency = np.fft.rfftfreq(len(t), t[1] - t[0])
        axes[1].plot(frequency, spectrum, lw=0.9, label=f"joint {joint + 1}")
        axes[1].axvline(excitation.resonances[joint], color=f"C{joint}", ls="--", lw=0.8)
    axes[0].set_xlabel("t [s]")
    axes[0].set_ylabel("link angle [rad]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].set_xlim(0, 1.5 * excitation.max_frequency)
    axes[1].set_xlabel("frequency [Hz] (dashed: resonances)")
    axes[1].set_ylabel("|link acceleration| [rad/s²]")
    axes[1].legend(loc="upper right", fontsize=8)
    for axis in axes:
        axis.grid(alpha=0.3)
    figure.suptitle(f"Five-bar identification excitation, harmonics up to {excitation.max_frequency:.2f} Hz")
    save_figure(figure, path)


def plot_identification(result, prediction: dict, reference: dict, path) -> None:
    """An identification: the filtered measured torque against the torque the identified model
    predicts, per joint, and every parameter's 95 % interval in % of its value, with the value of
    ``reference`` (:func:`fastarm.identification.reference_values` of the parameters given, by
    default the paper's) marked: per joint for the five-bar, once for PAR2's combinations."""
    bottom: list[Any] = ["p", "p"] if result.model == "par2" else ["joint1", "joint2"]
    figure, axes = plt.subplot_mosaic([["t1", "t2"], bottom], figsize=(12, 8), constrained_layout=True)
    for joint in range(2):
        axis = axes[f"t{joint + 1}"]
        axis.plot(prediction["t"], prediction["measured"][:, joint], color="black", lw=1.2, label="measured")
        axis.plot(prediction["t"], prediction["predicted"][:, joint], lw=0.8, label="identified model")
        error = prediction["normalised_rms_error"][joint]
        axis.set_title(f"joint {joint + 1}: torque, normalised RMS error {100 * error:.2f} %")
        axis.set_xlabel("t [s]")
        axis.set_ylabel("torque [N m] (filtered)")
        axis.legend(loc="upper right", fontsize=8)
        axis.grid(alpha=0.3)
    if result.model == "par2":
        _plot_intervals(axes["p"], result.parameters, reference, "both joints' combinations")
    else:
        for name in bottom:
            _plot_intervals(axes[name], result.parameters[name], reference[name], name.replace("joint", "joint "))
    figure.suptitle(f"Identification ({result.method}, {result.sensors}) of {result.source or 'a log'}")
    save_figure(figure, path)


def _plot_intervals(axis, entries: dict, given: dict, title: str) -> None:
    """Each parameter's 95 % interval in % of its identified value, and the given value."""
    names = list(entries)
    positions = np.arange(len(names))
    half_width = [1.96 * entries[n]["rel_std_pct"] for n in names]
    offsets = [100 * (given[n] / entries[n]["value"] - 1) for n in names]
    axis.errorbar(positions, np.zeros(len(names)), yerr=half_width, fmt="o", capsize=5, label="identified, 95 %")
    axis.plot(positions, offsets, "x", color="C3", label="parameters given")
    axis.set_xticks(positions, names)
    axis.set_title(title)
    axis.set_ylabel("% of the identified value")
    axis.set_yscale("symlog", linthresh=0.1)
    axis.legend(loc="upper right", fontsize=8)
    axis.grid(alpha=0.3, which="both")


def plot_tuning(result, path) -> None:
    """`fastarm tune`: the search's best −ln L against the evaluations (above the optimum, log
    scale), and each standard deviation learned against its start, with its 95 % interval."""
    figure, (search, values) = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    best = np.asarray(result.convergence)
    above = best - best[-1]
    finite = np.isfinite(above) & (above > 0)
    search.semilogy(np.arange(1, best.size + 1)[finite], above[finite], lw=1.2)
    search.set_xlabel("likelihood evaluations")
    search.set_ylabel("best −ln L − final")
    search.set_title(f"search: {best.size} evaluations, {result.restarts} restarts")
    search.grid(alpha=0.3, which="both")
    names = [f"{v['name']} [{v['unit']}]" for v in result.variances]
    learned = np.sqrt([v["value"] for v in result.variances])
    start = np.sqrt([v["initial"] for v in result.variances])
    # A standard error s of ln σ² is s/2 of ln σ: the interval is σ·exp(±1.96 s/2).
    spread = np.exp(1.96 * np.array([v["log_std"] or 0.0 for v in result.variances]) / 2)
    rows = np.arange(len(names))
    values.scatter(start / learned, rows, marker="x", color="0.5", label="start")
    values.errorbar(np.ones_like(learned), rows, xerr=[1 - 1 / spread, spread - 1], fmt="o", label="learned, 95 %")
    values.set_xscale("log")
    values.set_yticks(rows, names, fontsize=8)
    values.invert_yaxis()
    values.set_xlabel("standard deviation / learned value")
    b, a = result.before, result.after
    values.set_title(
        f"ln L {b['log_likelihood']:.1f} → {a['log_likelihood']:.1f}, mean NIS {b['mean_nis']:.2f} → "
        f"{a['mean_nis']:.2f} ({a['mean_components']:.0f} consistent)",
        fontsize=9,
    )
    values.legend(fontsize=8)
    values.grid(alpha=0.3, which="both")
    save_figure(figure, path)


def plot_tuning_study(simulation: FiveBarSimulation, runs: dict, tuning, path) -> None:
    """The noise-learning study's first draw: link acceleration and jerk of both joints, truth
    against the filter with the paper's Q and R, with the learned ones and smoothed, over 1 to
    5 s; the title gives the likelihood before and after."""
    figure, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True, constrained_layout=True)
    shown = (simulation.t >= 1.0) & (simulation.t <= 5.0)
    t = simulation.t[shown]
    for column, joint in enumerate((1, 2)):
        for row, (prefix, label, unit) in enumerate(_LINK_ROWS[2:]):
            axis = axes[row, column]
            name = f"{prefix}{joint}"
            axis.plot(t, simulation.true(name)[shown], color="k", lw=1.6, label="truth")
            for (variant, result), style in zip(runs.items(), ("-", "--", "-"), strict=True):
                axis.plot(t, result.estimate(name)[shown], style, lw=1.0, label=variant)
            axis.set_ylabel(f"{label} {joint} [{unit}]")
            axis.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    b, a = tuning.before, tuning.after
    figure.suptitle(
        f"Q and R learned from the log: ln L {b['log_likelihood']:.0f} → {a['log_likelihood']:.0f}, mean NIS "
        f"{b['mean_nis']:.2f} → {a['mean_nis']:.2f} ({a['mean_components']:.0f} if consistent)"
    )
    save_figure(figure, path)


def plot_arm_simulation(simulation, path: str | os.PathLike[str], estimate=None) -> None:
    """An arm's true link angle, velocity, acceleration and (elastic) jerk per joint against
    time, one column of panels per joint; with ``estimate`` (an
    :class:`~fastarm.estimation.EstimationResult` of the same log), the estimates over them."""
    robot = simulation.robot
    rows = [row for row in _ARM_ROWS if f"true_{row[0]}_{robot.joint_names[0]}" in simulation.columns]
    figure, axes = plt.subplots(
        len(rows), robot.dof, figsize=(2.6 * robot.dof + 1, 2.2 * len(rows) + 1), sharex=True, squeeze=False
    )
    for r, (family, label, unit) in enumerate(rows):
        for j, joint in enumerate(robot.joint_names):
            axis = axes[r, j]
            axis.plot(simulation.t, simulation.column(f"true_{family}_{joint}"), lw=1.2, label="truth")
            if estimate is not None:
                axis.plot(estimate.t, estimate.estimate(f"{family}_{joint}"), lw=0.8, ls="--", label="estimate")
            axis.grid(alpha=0.3)
            if r == 0:
                axis.set_title(joint, fontsize=9)
            if j == 0:
                axis.set_ylabel(f"{label} [{unit}]")
    axes[0, 0].legend(loc="best", fontsize=7)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    what = "truth and estimates" if estimate is not None else "simulated truth"
    figure.suptitle(f"{robot.name}: {robot.kind} arm, {what}")
    figure.tight_layout()
    save_figure(figure, path)


_ARM_ROWS = (
    ("q", "angle", "rad"),
    ("dq", "velocity", "rad/s"),
    ("ddq", "acceleration", "rad/s²"),
    ("dddq", "jerk", "rad/s³"),
)
