"""The ``fastarm`` command line. Every subcommand has ``--help``; errors are one line on
stderr and exit code 2."""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import sys
from pathlib import Path

from . import __version__, bench, fivebar, montecarlo, sweep
from .errors import FastarmError, InputError

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (FastarmError, OSError) as error:
        print(f"fastarm: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fastarm: interrupted", file=sys.stderr)
        return 130


class _Parser(argparse.ArgumentParser):
    """argparse, with a hint where its message would leave a user stuck: a value that begins
    with a minus sign (``--q-diag -1,1``) reads as an option, so argparse says the option
    "expected one argument"; the hint says to write ``--q-diag=-1,1`` instead."""

    def error(self, message: str):
        missing = re.match(r"argument ([^:/ ]+)(?:/\S+)?: expected one argument$", message)
        if missing:
            option = missing.group(1)
            message += f" (a value that begins with a minus sign goes after '=': {option}=-1,...)"
        super().error(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="fastarm",
        description="State estimation and control of fast and flexible robot manipulators.",
    )
    parser.add_argument("--version", action="version", version=f"fastarm {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    _add_simulate(commands)
    _add_estimate(commands)
    _add_tune(commands)
    _add_reproduce(commands)
    _add_trajectory(commands)
    _add_control(commands)
    _add_identify(commands)
    _add_calibrate(commands)
    _add_params(commands)
    montecarlo.add_command(commands)
    bench.add_command(commands)
    sweep.add_command(commands)
    return parser


def _parameter_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE.toml", help="TOML file of parameter overrides (name = number)")
    parser.add_argument(
        "--set",
        metavar="NAME=VALUE",
        action="append",
        default=[],
        type=_assignment,
        help="override one parameter, e.g. --set K1=120 (repeatable; applied after --params)",
    )


def _assignment(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        if not sep or not name.strip():
            raise ValueError
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=NUMBER, got {text!r}") from None


def integer_option(name: str, text: str) -> int:
    """The integer value ``text`` of the option ``--name``; raises :class:`fastarm.InputError` if
    it is not one (so that the command, not argparse, reports it, as for the other settings)."""
    try:
        return int(text)
    except ValueError:
        raise InputError(f"--{name} {text!r}: expected an integer") from None


def _resolved_parameters(args) -> dict[str, float]:
    model = getattr(args, "model", "fivebar")
    if model == "par2":
        from . import par2

        return par2.parameters(args.params, **dict(args.set))
    return fivebar.parameters(args.params, **dict(args.set))


def _add_simulate(commands) -> None:
    paper = fivebar.PAPER
    parser = commands.add_parser(
        "simulate",
        help="simulate a robot's truth and noisy sensors to a CSV file",
        description="fivebar: simulate the five-bar's truth (RK4, 1 ms substeps) and its noisy position and "
        "velocity sensors (the paper's R), and write one CSV: t, the measurements q_l1,q_l2,dq_l1,dq_l2, "
        "the inputs u1,u2, then the true_* columns. par2: run PAR2's closed loop (--controller pd or dm) on "
        "--cycles of the Table I cycle at 2 kHz and write its log: t, the encoder angles q1,q2, the torques "
        "tau1,tau2 (each held from its sample to the next), then true_q1,true_q2,true_dq1,true_dq2.",
    )
    parser.add_argument("model", choices=["fivebar", "par2", "robot"], help="robot model (robot: an arm from --robot)")
    _robot_options(parser)
    parser.add_argument(
        "--trajectory",
        default="sine",
        metavar="sine|FILE",
        help="robot: the reference, sine (every joint 0.3 rad at 0.3 Hz about the middle of its limits, phases "
        "staggered) or a CSV with columns t, q_d_<joint> (default %(default)s)",
    )
    parser.add_argument(
        "--bandwidth", type=float, default=5.0, help="robot: the built-in controller's bandwidth in Hz (default 5)"
    )
    parser.add_argument(
        "--velocity-std", type=float, metavar="RAD_PER_S", help="robot: add velocity sensors with this noise"
    )
    parser.add_argument(
        "--torque-std", type=float, metavar="NM", help="robot, elastic: add joint-torque sensors with this noise"
    )
    parser.add_argument("--controller", default="pd", help="par2: pd or dm (default %(default)s)")
    parser.add_argument("--cycles", type=int, default=3, help="par2: pick-and-place cycles (default %(default)s)")
    parser.add_argument(
        "--duration", type=float, default=paper["duration"], help="length of the run in s (default %(default)s)"
    )
    parser.add_argument(
        "--dt", type=float, help=f"sampling period in s (default {paper['sample_period']}; robot: 0.001)"
    )
    parser.add_argument("--seed", type=int, default=1, help="measurement noise seed (default %(default)s)")
    parser.add_argument(
        "--u",
        type=float,
        nargs=2,
        metavar=("U1", "U2"),
        default=paper["input"],
        help="constant input torques in N m (default: the paper's 2 5)",
    )
    parser.add_argument("--output", "-o", required=True, type=Path, help="CSV file to write")
    parser.add_argument(
        "--plot", type=Path, metavar="FILE.png", help="also draw angle, velocity, acceleration and jerk"
    )
    _parameter_options(parser)
    parser.set_defaults(run=_simulate)


def _simulate(args) -> int:
    from .io.measurements import write_simulation

    if args.model == "par2":
        return _simulate_par2(args)
    if args.model == "robot":
        return _simulate_robot(args)
    dt = fivebar.PAPER["sample_period"] if args.dt is None else args.dt
    simulation = fivebar.simulate(args.duration, dt, args.seed, args.u, params=_resolved_parameters(args))
    write_simulation(args.output, simulation)
    print(f"wrote {args.output} ({len(simulation.t)} rows, t = 0 to {simulation.t[-1]:.3f} s)")
    if args.plot:
        from .plots import plot_fivebar_simulation

        plot_fivebar_simulation(simulation, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _simulate_robot(args) -> int:
    from . import robot
    from .io.logs import write_log

    arm = _robot(args, required_for="simulate robot")
    simulation = robot.simulate(
        arm,
        trajectory=args.trajectory,
        duration=args.duration,
        dt=1e-3 if args.dt is None else args.dt,
        seed=args.seed,
        bandwidth=args.bandwidth,
        velocity_std=args.velocity_std,
        torque_std=args.torque_std,
    )
    write_log(args.output, list(simulation.columns), simulation.table)
    print(
        f"wrote {args.output} ({simulation.t.size} rows, t = 0 to {simulation.t[-1]:.3f} s; {arm.kind} "
        f"{arm.name}, {arm.dof} joints)"
    )
    if args.plot:
        from .plots import plot_arm_simulation

        plot_arm_simulation(simulation, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _robot_options(parser: argparse.ArgumentParser) -> None:
    """--robot, --elasticity, --tip: an arm from its URDF."""
    parser.add_argument("--robot", type=Path, metavar="FILE.urdf", help="an arm from its URDF (1 to 7 movable joints)")
    parser.add_argument(
        "--elasticity",
        type=Path,
        metavar="FILE.toml",
        help="with --robot: the joints' elasticity table (stiffness, damping, rotor_inertia, ...); without it the "
        "arm is rigid",
    )
    parser.add_argument("--tip", metavar="LINK", help="with --robot: the chain's tip link (default: the unique chain)")


def _robot(args, required_for: str):
    """The arm of --robot, --elasticity and --tip."""
    from . import robot

    if args.robot is None:
        raise InputError(f"{required_for} needs --robot FILE.urdf")
    return robot.load(args.robot, tip=args.tip, elasticity=args.elasticity)


def _simulate_par2(args) -> int:
    import numpy as np

    from . import control
    from .io.logs import write_log

    if args.controller not in control.CONTROLLERS:
        raise InputError(f"--controller {args.controller!r}: choose one of {', '.join(control.CONTROLLERS)}")
    run = control.closed_loop(args.controller, cycles=args.cycles, params=_resolved_parameters(args))
    columns = {
        "t": run["t"],
        **{f"q{i + 1}": run["q_measured"][:, i] for i in range(2)},
        **{f"tau{i + 1}": run["tau"][:, i] for i in range(2)},
        **{f"true_q{i + 1}": run["q"][:, i] for i in range(2)},
        **{f"true_dq{i + 1}": run["dq"][:, i] for i in range(2)},
    }
    write_log(args.output, list(columns), np.column_stack(list(columns.values())))
    m = run.metrics
    print(
        f"wrote {args.output} ({len(run['t'])} rows, {args.cycles} cycles of {args.controller}; error peaks "
        f"{m['error_peaks_deg'][0]:+.3f} to {m['error_peaks_deg'][1]:+.3f} deg)"
    )
    return 0


def _diagonal(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _bag_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--topic", help="bags only: the sensor_msgs/msg/JointState topic (default /joint_states)")
    parser.add_argument(
        "--joints",
        type=lambda text: [name.strip() for name in text.split(",")],
        metavar="NAME,NAME",
        help="bags only: the bag's names of the joints of link 1 and link 2, in this order (required for the "
        "five-bar); with --robot, of the arm's joints, base first (default: the URDF's joint names)",
    )
    parser.add_argument(
        "--motor-joints",
        type=lambda text: [name.strip() for name in text.split(",")],
        metavar="NAME,NAME",
        help="bags only: the bag's names of the motors of joints 1 and 2 (motor encoders; their efforts are the "
        "torques)",
    )


def _add_estimate(commands) -> None:
    parser = commands.add_parser(
        "estimate",
        help="estimate velocity, acceleration and jerk from a measurement log",
        description="Run an EKF or UKF over a measurement log (CSV or Parquet with columns t,q_l1,q_l2, optionally "
        "dq_l1,dq_l2 (without them: no velocity sensor) and u1,u2; other columns are ignored; an empty cell is a "
        "missing value; or the JointState topic "
        "of a ROS 2 bag, see --topic and --joints) and write, for each of q_l1,q_l2,"
        "q_m1,q_m2,dq_l1,dq_l2,dq_m1,dq_m2,ddq_l1,ddq_l2,dddq_l1,dddq_l2, the estimate and <name>_std, then nis. "
        "Every setting defaults to the paper's.",
    )
    parser.add_argument(
        "input", type=Path, help="measurement log: .csv, .parquet, or a ROS 2 bag (its folder, a .db3 or .mcap file)"
    )
    parser.add_argument("--output", "-o", required=True, type=Path, help="file to write, .csv or .parquet")
    _filter_options(parser)
    parser.add_argument(
        "--noise",
        type=Path,
        metavar="NOISE.toml",
        help="Q and R (and P0 if it gives one) from a noise file, e.g. written by `fastarm tune`; "
        "not with --q-diag, --q-period, --r-diag or --p0-diag",
    )
    parser.add_argument(
        "--smooth",
        action="store_true",
        help="after the forward pass, run the Rauch-Tung-Striebel smoother back over the log: every estimate then "
        "uses the whole log, past and future rows (same columns; nis stays the forward pass's). The forward pass "
        "is kept in temporary files next to the output (1.2 to 2.6 kB per row), the memory stays a few batches",
    )
    parser.set_defaults(run=_estimate)


def _filter_options(parser: argparse.ArgumentParser) -> None:
    """The log's options and the filter's settings, shared by `estimate` and `tune`."""
    from .estimation import FILTERS, FORMULATIONS, INITIALISATIONS, REPAIR_POLICIES

    _bag_options(parser)
    parser.add_argument("--model", choices=["fivebar"], default="fivebar", help="robot model (default %(default)s)")
    _robot_options(parser)
    parser.add_argument(
        "--filter", choices=FILTERS, help="ukf is the paper's augmented UKF (default ukf; with --robot: ekf)"
    )
    parser.add_argument(
        "--formulation",
        choices=FORMULATIONS,
        help="default: encoders when the log has motor encoder columns q_m1, q_m2, else consistent",
    )
    parser.add_argument(
        "--init",
        choices=INITIALISATIONS,
        help="initial state: the paper's x0 or the first measurement (default paper; with --robot: first-measurement)",
    )
    parser.add_argument(
        "--q-diag",
        type=_diagonal,
        metavar="V,V,...",
        help="diagonal of Q (12 or 8 values), the process noise over --q-period",
    )
    parser.add_argument(
        "--q-period",
        type=float,
        metavar="SECONDS",
        help="the time Q is the noise of: a step of dt adds Q dt / SECONDS (default 0.014, the paper's step)",
    )
    parser.add_argument("--r-diag", type=_diagonal, metavar="V,V,V,V", help="diagonal of R (4 values; encoders: 6)")
    parser.add_argument("--p0-diag", type=_diagonal, metavar="V,V,...", help="diagonal of P0 (12 or 8 values)")
    parser.add_argument("--alpha", type=float, help="UKF spread α (default 0.001)")
    parser.add_argument("--beta", type=float, help="UKF β (default 2)")
    parser.add_argument("--kappa", type=float, help="UKF κ (default 0)")
    parser.add_argument(
        "--repair", choices=REPAIR_POLICIES, default="jitter", help="covariance repair policy (default %(default)s)"
    )
    parser.add_argument(
        "--gate",
        type=float,
        metavar="CHI2",
        help="reject a measurement component whose ν²/S exceeds CHI2 "
        "(1 degree of freedom; 25 = 5 standard deviations); default: no gate",
    )
    parser.add_argument(
        "--stuck-after",
        type=float,
        metavar="SECONDS",
        help="a reading that repeats exactly for SECONDS while the filter says the quantity moved is stuck: not "
        "fused until it changes, and reported (default 0.1; 0 turns the detection off)",
    )
    _parameter_options(parser)


def _measurements(args):
    """The log of `estimate` and `tune`, its formulation, its measurement matrix and the names of
    the matrix's columns."""
    import numpy as np

    from .io.logs import read_log

    log = read_log(args.input, topic=args.topic, joints=args.joints, motor_joints=args.motor_joints)
    motor = [log.extra[name] for name in fivebar.MOTOR_COLUMNS if name in log.extra]
    formulation = args.formulation or ("encoders" if len(motor) == 2 else "consistent")
    columns = fivebar.MEASUREMENT_COLUMNS
    if formulation != "encoders":
        return log, formulation, log.z, columns
    if len(motor) != 2:
        raise InputError(f"--formulation encoders needs the motor encoder columns {', '.join(fivebar.MOTOR_COLUMNS)}")
    z = np.column_stack([log.z[:, :2], *motor, log.z[:, 2:]])
    return log, formulation, z, (*columns[:2], *fivebar.MOTOR_COLUMNS, *columns[2:])


def _arm_log(args, arm):
    """An arm's whole log (`tune`), its kind, its measurement matrix and column names."""
    from .streaming import arm_batches

    batches = list(arm_batches(args.input, 1 << 62, arm, args.topic, args.joints, args.motor_joints)[0])
    return batches[0], arm.kind, batches[0].z, tuple(arm.measurement_names)


def _filter_settings(args, formulation: str) -> dict:
    """The filter's settings of `estimate` and `tune` as :func:`fastarm.estimate` takes them."""
    matrices = {"P0": args.p0_diag, "Q": args.q_diag, "R": args.r_diag, "Q_period": args.q_period}
    if getattr(args, "noise", None) is not None:
        from .io.noise import read_noise

        flags = {"P0": "--p0-diag", "Q": "--q-diag", "R": "--r-diag", "Q_period": "--q-period"}
        given = [flags[name] for name, value in matrices.items() if value is not None]
        if given:
            raise InputError(f"--noise gives the covariances: leave out {', '.join(given)}")
        noise = read_noise(args.noise)
        if noise.formulation != formulation:
            raise InputError(
                f"{args.noise} is for the {noise.formulation} formulation, the log runs the {formulation} one "
                f"(give --formulation {noise.formulation}, or tune for {formulation})"
            )
        matrices = noise.settings()
    if args.stuck_after is not None and not args.stuck_after >= 0:
        raise InputError(f"--stuck-after = {args.stuck_after}: must be a time in s, or 0 for no detection")
    stuck = {} if args.stuck_after is None else {"stuck_after": args.stuck_after or None}
    arm = args.robot is not None
    return {
        "init": args.init or ("first-measurement" if arm else "paper"),
        **matrices,
        **stuck,
        "alpha": args.alpha,
        "beta": args.beta,
        "kappa": args.kappa,
        "repair": args.repair,
        "gate": args.gate,
        "params": None if arm else _resolved_parameters(args),
    }


def _estimate(args) -> int:
    from .io.logs import output_format

    output_format(args.output)
    from .streaming import estimate_file

    model = _estimation_model(args)
    formulation = args.formulation or (model.kind if args.robot else _default_formulation(args))
    settings = _filter_settings(args, formulation)
    summary = estimate_file(
        args.input,
        args.output,
        model,
        args.filter,
        formulation,
        smooth=args.smooth,
        topic=args.topic,
        joints=args.joints,
        motor_joints=args.motor_joints,
        **settings,
    )
    _print_estimate(args, summary["rows"], formulation, summary["diagnostics"], summary["reordered"])
    _print_stuck(summary["stuck_episodes"])
    return 0


def _estimation_model(args):
    """The model of `estimate` and `tune`: --model, or the arm of --robot; sets the filter's
    default (the EKF for an arm: the augmented UKF's 2n + m dimensions are many for an arm)."""
    if args.robot is None:
        if args.elasticity is not None or args.tip is not None:
            raise InputError("--elasticity and --tip go with --robot FILE.urdf")
        args.filter = args.filter or "ukf"
        return args.model
    args.filter = args.filter or "ekf"
    return _robot(args, required_for="an arm's estimate")


def _default_formulation(args) -> str:
    """``encoders`` when the log has motor encoders (columns q_m1, q_m2, or --motor-joints for a
    bag), else ``consistent``; a log that cannot be read gets its error from the reader."""
    from .io.logs import log_columns

    columns = log_columns(args.input) if args.motor_joints is None else fivebar.MOTOR_COLUMNS
    return "encoders" if all(name in columns for name in fivebar.MOTOR_COLUMNS) else "consistent"


def _print_estimate(args, rows: int, formulation: str, d: dict, reordered: int) -> None:
    print(
        f"wrote {args.output} ({rows} rows; {args.filter}{' smoothed' if args.smooth else ''}, "
        f"{formulation} formulation; "
        f"covariance repairs {d['repairs']}, skipped updates {d['skipped_updates']}, "
        f"rejected outliers {d['rejected_components']})"
        + (f"; {reordered} messages reordered by header stamp" if reordered else "")
    )


def _print_stuck(episodes) -> None:
    for channel, start, end in episodes:
        print(f"  {channel} stuck from t = {start:.3f} s to " + ("the end" if end is None else f"t = {end:.3f} s"))


def _add_tune(commands) -> None:
    from .tuning import STRUCTURES

    parser = commands.add_parser(
        "tune",
        help="learn the noise covariances Q and R from a measurement log",
        description="Learn Q and R for a filter from a measurement log alone (no truth columns are used): the "
        "values under which the filter's innovations are most likely (maximum likelihood, Nelder-Mead with "
        "restarts), with each learned variance's standard error from the likelihood's curvature, and the "
        "log-likelihood and mean NIS before and after. The log is read as by `fastarm estimate`; the search "
        "starts from the filter's Q and R (the paper's, or --q-diag, --r-diag). Writes a noise file for "
        "`fastarm estimate --noise`.",
    )
    parser.add_argument(
        "input", type=Path, help="measurement log: .csv, .parquet, or a ROS 2 bag (its folder, a .db3 or .mcap file)"
    )
    parser.add_argument(
        "--output", "-o", required=True, type=Path, metavar="NOISE.toml", help="noise file to write (TOML)"
    )
    parser.add_argument(
        "--structure",
        choices=STRUCTURES,
        default=STRUCTURES[0],
        help="physical: one variance per unmodelled torque (each link, each motor) and per sensor; diagonal: one "
        "per state and per sensor (default %(default)s)",
    )
    _filter_options(parser)
    parser.add_argument(
        "--max-evaluations",
        type=int,
        default=20_000,
        metavar="N",
        help="largest number of filter passes of the search (default %(default)s)",
    )
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the whole result as JSON")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="figure of the search's convergence and the NIS")
    parser.set_defaults(run=_tune)


def _tune(args) -> int:
    import json

    from .io.atomic import atomic_output, check_folder
    from .io.noise import write_noise
    from .tuning import tune

    for path in (args.output, args.json, args.plot):
        if path is not None:
            check_folder(path)
    if args.max_evaluations < 1:
        raise InputError(f"--max-evaluations = {args.max_evaluations}: must be at least 1")
    model = _estimation_model(args)
    log, formulation, z, _ = _measurements(args) if args.robot is None else _arm_log(args, model)
    settings = _filter_settings(args, formulation)
    result = tune(
        model,
        args.filter,
        formulation,
        t=log.t,
        z=z,
        u=log.u,
        structure=args.structure,
        max_evaluations=args.max_evaluations,
        **settings,
    )
    summary = _tuning_summary(args, result)
    for v in result.variances:
        error = "not determined" if v["log_std"] is None else f"±{50 * v['log_std']:.1f} %"
        print(
            f"  {v['kind']:>11} {v['name']:<10} σ = {v['value'] ** 0.5:.4g} {v['unit']} ({error}"
            + ("; at the edge of the search range" if v["at_bound"] else "")
            + ")"
        )
    b, a = result.before, result.after
    print(
        f"log-likelihood {b['log_likelihood']:.2f} -> {a['log_likelihood']:.2f}; mean NIS {b['mean_nis']:.3g} -> "
        f"{a['mean_nis']:.3g} (consistent: {a['mean_components']:.3g}); {len(result.convergence)} evaluations, "
        f"{result.restarts} restarts" + ("" if result.converged else ", NOT converged (raise --max-evaluations)")
    )
    write_noise(args.output, formulation, result.Q, result.R, result.settings["Q_period"], summary)
    print(f"wrote {args.output}")
    if args.json:
        with atomic_output(args.json) as stream:
            json.dump({**summary, "Q": result.Q.tolist(), "R": result.R.tolist()}, stream, indent=2)
        print(f"wrote {args.json}")
    if args.plot:
        from .plots import plot_tuning

        plot_tuning(result, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _tuning_summary(args, result) -> dict:
    """What `fastarm tune` found, flat, for the noise file's [learned] table and the JSON."""
    return {
        "log": str(args.input),
        "filter": args.filter,
        "structure": args.structure,
        "log_likelihood_before": result.before["log_likelihood"],
        "log_likelihood_after": result.after["log_likelihood"],
        "mean_nis_before": result.before["mean_nis"],
        "mean_nis_after": result.after["mean_nis"],
        "mean_nis_consistent": result.after["mean_components"],
        "evaluations": len(result.convergence),
        "restarts": result.restarts,
        "converged": result.converged,
        "hessian_positive_definite": result.hessian_positive_definite,
        "variance": [
            {key: v[key] for key in ("name", "kind", "unit", "initial", "value", "log_std", "at_bound")}
            for v in result.variances
        ],
    }


def _add_reproduce(commands) -> None:
    parser = commands.add_parser(
        "reproduce",
        help="reproduce a paper's experiment: figures, metrics.json and report.md",
        description="fivebar: simulate the paper's scenario, run EKF, UKF (augmented) and UKF (additive) in the "
        "paper and the consistent formulation on the same data, and write the figures of the paper's Figs. 4-11, "
        "metrics.json (rmse.<filter>.<formulation>.<quantity> over t > 1 s, repair counters) and report.md. "
        "par2: PD, the dual-mode controller (project default and Table II as printed), the observer comparison and the "
        "gamma/M_theta study on the 20 G cycle at 2 kHz: the paper's Figs. 5-9, metrics.json with Table III's metrics, "
        "report.md. fivebar-control: every five-bar tracking controller with every state source over 20 seeds and "
        "the robustness to ±10 %% model error over 100 draws, metrics.json and report.md. identification: the "
        "five-bar identification's accuracy and interval coverage over 100 seeded closed-loop logs per method, on "
        "the paper's robot and another, metrics.json and report.md. tuning: Q and R learned from the log on 5 draws of "
        "a robot ±10 %% off with an unmodelled torque, the EKF and the smoother against the paper's Q and R, "
        "metrics.json and report.md. all: every one, with "
        "results/report.md and a self-contained results/report.html.",
    )
    parser.add_argument(
        "experiment",
        choices=["fivebar", "par2", "fivebar-control", "identification", "tuning", "arm", "all"],
        help="which experiment (fivebar-control: the five-bar tracking loop's benchmark and robustness; "
        "identification: the five-bar's identification from logs; tuning: Q and R learned from logs of robots "
        "the filter does not know; arm: the shipped three-joint elastic arm from its URDF, simulated and "
        "estimated; all: every one, one report)",
    )
    parser.add_argument(
        "--output-dir", type=Path, default=Path("results"), help="folder to write (default %(default)s)"
    )
    parser.add_argument("--seed", type=int, default=1, help="measurement noise seed (default %(default)s)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a quick look in a fraction of the time: fewer seeds, draws and logs (five-bar 5 seeds, five-bar "
        "control 3 seeds and 10 draws, identification 10 logs per robot, tuning 1 draw); the same figures and "
        "tables, with their "
        "counts stated",
    )
    parser.add_argument(
        "--sweep",
        type=Path,
        metavar="DIR",
        help="all only: add the sweep section from the result folder of `fastarm sweep` (figures in OUTPUT_DIR/sweep)",
    )
    parser.set_defaults(run=_reproduce)


def _reproduce(args) -> int:
    from . import identification
    from .experiments import fivebar_reproduction as fivebar_paper
    from .experiments import par2_reproduction as par2_paper

    if args.sweep is not None and args.experiment != "all":
        raise InputError("--sweep needs the experiment 'all'")
    if args.sweep is not None:
        sweep.read_results(args.sweep)  # fail before the long runs if the folder holds no sweep result
    sections = []
    if args.experiment in ("fivebar", "all"):
        folder = args.output_dir if args.experiment == "fivebar" else args.output_dir / "fivebar"
        seeds = fivebar_paper.QUICK_SEEDS if args.quick else fivebar_paper.SEEDS
        result = fivebar_paper.write(fivebar_paper.run(args.seed, seeds), folder)
        for name, r in result["paper_over_consistent_rmse"].items():
            print(
                f"{name:>12}: paper/consistent RMSE  acceleration {r['ddq_l1']:.1f}x {r['ddq_l2']:.1f}x  "
                f"jerk {r['dddq_l1']:.1f}x {r['dddq_l2']:.1f}x"
            )
        sections.append(fivebar_paper.report_markdown(result, prefix="fivebar/"))
    if args.experiment in ("par2", "all"):
        folder = args.output_dir if args.experiment == "par2" else args.output_dir / "par2"
        result = par2_paper.write(par2_paper.run(), folder)
        gain = result["improvement"]
        print(
            f"PAR2: DM over PD {gain['peak_to_peak_pct']:.1f} % overall, {gain['stop_peak_to_peak_pct']:.1f} % at the "
            "stop points (paper: 37 %, 70 %)"
        )
        sections.append(par2_paper.report_markdown(result, prefix="par2/"))
    if args.experiment in ("fivebar-control", "all"):
        from .experiments import fivebar_control_reproduction as fivebar_control_study

        folder = args.output_dir if args.experiment == "fivebar-control" else args.output_dir / "fivebar_control"
        result = fivebar_control_study.write(fivebar_control_study.run(args.quick), folder)
        fl = result["benchmark"]["feedback-linearization"]["ekf"]["link_rmse_rad"]["mean"]
        robust = result["robustness"]["feedback-linearization-disturbance"]["ekf"]
        print(
            f"five-bar control: feedback linearisation with the EKF {1e3 * fl:.3f} mrad; its disturbance variant "
            f"under ±10 % model error stable in {100 * robust['stable_fraction']:.0f} % of the draws, median "
            f"{1e3 * (robust['link_rmse_rad']['median'] or math.inf):.3f} mrad"
        )
        sections.append(fivebar_control_study.report_markdown(result, prefix="fivebar_control/"))
    if args.experiment in ("identification", "all"):
        from .experiments import identification_reproduction as identification_study

        folder = args.output_dir if args.experiment == "identification" else args.output_dir / "identification"
        result = identification_study.write(identification_study.run(args.quick), folder)
        wls = result["coverage"]["paper"]["two-encoder"][identification.DEFAULT_METHOD]
        worst = min(e["coverage"] for joint in wls.values() for e in joint.values())
        print(
            f"identification ({identification.DEFAULT_METHOD}, {result['settings']['logs']} logs): lowest coverage "
            f"of the 95 % intervals {100 * worst:.0f} %, largest B error "
            f"{max(joint['B']['max_error_pct'] for joint in wls.values()):.2f} %"
        )
        sections.append(identification_study.report_markdown(result, prefix="identification/"))
    if args.experiment in ("tuning", "all"):
        from .experiments import tuning_study

        folder = args.output_dir if args.experiment == "tuning" else args.output_dir / "tuning"
        result = tuning_study.write(tuning_study.run(args.quick), folder)
        print(
            f"noise learning ({result['settings']['draws']} draws): largest RMSE ratio to the paper's Q and R "
            + ", ".join(f"{name} {value:.2f}" for name, value in result["worst_ratio"].items())
        )
        sections.append(tuning_study.report_markdown(result, prefix="tuning/"))
    if args.experiment in ("arm", "all"):
        from .experiments import arm_example

        folder = args.output_dir if args.experiment == "arm" else args.output_dir / "arm"
        result = arm_example.write(arm_example.run(), folder)
        print(
            f"arm from its URDF ({result['settings']['robot']}, {result['settings']['kind']}): largest RMSE "
            + ", ".join(f"{q} {100 * max(j.values()):.1f} %" for q, j in result["errors"].items())
            + " of the RMS"
        )
        sections.append(arm_example.report_markdown(result, prefix="arm/"))
    if args.sweep is not None:
        from .sweep_report import write as write_sweep

        sections.append(write_sweep(args.sweep, args.output_dir / "sweep", prefix="sweep/"))
    if args.experiment == "all":
        from .report import write_report

        write_report(args.output_dir, sections, title="fastarm: reproduction of both papers, and beyond")
        print(f"wrote {args.output_dir}/report.md and {args.output_dir}/report.html")
    else:
        print(f"wrote {args.output_dir}/report.md, metrics.json and figures")
    return 0


def _add_calibrate(commands) -> None:
    parser = commands.add_parser(
        "calibrate",
        help="fit the PAR2 plant so that PD reproduces Table III's PD spreads",
        description="Fit the PAR2 plant's mass scale (M1, M2, M_p, J_rotor) and dry friction f_d so that PD with "
        "Table II's gains, the model-based observer, 2 kHz sampling and 2^17-count encoders gives Table III's PD "
        "spreads (peak-to-peak 7.45 deg overall, 4.6 deg at the stop points), starting from the reference "
        "values (with --set overrides). Writes the fitted parameters as a TOML file usable with --params. The plant "
        "is fitted to PD only, never to the dual-mode result; the shipped defaults are this command's result.",
    )
    parser.add_argument("model", choices=["par2"], help="robot model")
    parser.add_argument("--output", "-o", type=Path, required=True, help="TOML parameter file to write")
    parser.add_argument(
        "--set",
        metavar="NAME=VALUE",
        action="append",
        default=[],
        type=_assignment,
        help="change a reference parameter before fitting (repeatable)",
    )
    parser.set_defaults(run=_calibrate)


def _calibrate(args) -> int:
    from .control import calibrate
    from .io.atomic import atomic_output

    result = calibrate(dict(args.set))
    with atomic_output(args.output) as stream:
        stream.write(result["toml"])
    print(
        f"mass scale {result['mass_scale']:.6f}, f_d {result['dry_friction']:.6f} N m: PD gives "
        f"{result['peak_to_peak_deg']:.3f} deg overall and {result['stop_peak_to_peak_deg']:.3f} deg "
        "at the stop points "
        f"(Table III: 7.45, 4.6) after {result['evaluations']} closed-loop runs"
    )
    print(f"wrote {args.output}")
    return 0


def _add_trajectory(commands) -> None:
    from .par2 import TABLE_I

    parser = commands.add_parser(
        "trajectory",
        help="generate a reference: the PAR2 pick-and-place cycle, or the five-bar's identification excitation",
        description="par2: the Table I pick-and-place cycle (go, dwell, back, dwell) with a jerk-limited "
        "double-S time law on a straight line, mapped exactly to joint references through the inverse geometric "
        "model; writes t,x,z,dx,dz,ddx,ddz,q1,q2,dq1,dq2,ddq1,ddq2 (SI units: s, m, m/s, m/s², rad, rad/s, rad/s²). "
        "fivebar --excitation: a multisine per joint (harmonics of --fundamental up to --max-frequency, by default "
        "2.5 times the higher joint resonance; amplitudes as 1/k², Schroeder phases, faded in and out) scaled to "
        "the position, velocity and torque limits; writes t,q_d1,q_d2 for fastarm control fivebar --trajectory.",
    )
    parser.add_argument("model", choices=["par2", "fivebar"], help="robot model")
    parser.add_argument("--output", "-o", type=Path, help="CSV file to write")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="draw the path, the robot and the time laws")
    parser.add_argument("--dt", type=float, help="sampling period in s (default: 0.0005 for par2, 0.001 for fivebar)")
    parser.add_argument("--cycles", type=int, default=TABLE_I["cycles"], help="number of cycles (default %(default)s)")
    parser.add_argument(
        "--period", type=float, default=TABLE_I["period"], help="cycle period in s (default %(default)s)"
    )
    parser.add_argument(
        "--v-max", type=float, default=TABLE_I["max_velocity"], help="speed limit in m/s (default %(default)s)"
    )
    parser.add_argument(
        "--a-max",
        type=float,
        default=TABLE_I["max_acceleration"],
        help="acceleration limit in m/s² (default %(default)s = 20 G)",
    )
    parser.add_argument(
        "--j-max", type=float, default=TABLE_I["max_jerk"], help="jerk limit in m/s³ (default %(default)s)"
    )
    parser.add_argument(
        "--start", type=float, nargs=2, metavar=("X", "Z"), default=TABLE_I["start"], help="start point in m"
    )
    parser.add_argument("--end", type=float, nargs=2, metavar=("X", "Z"), default=TABLE_I["end"], help="end point in m")
    from .fivebar_control import EXCITATION_DEFAULTS as EXC

    group = parser.add_argument_group("five-bar excitation (fivebar --excitation)")
    group.add_argument("--excitation", action="store_true", help="the identification excitation (fivebar)")
    group.add_argument("--duration", type=float, default=EXC["duration"], help="length in s (default %(default)s)")
    group.add_argument(
        "--fundamental", type=float, default=EXC["fundamental"], help="lowest harmonic in Hz (default %(default)s)"
    )
    group.add_argument(
        "--max-frequency",
        type=float,
        help=f"highest harmonic in Hz (default {EXC['resonance_margin']:g} times the higher joint resonance)",
    )
    group.add_argument("--fade", type=float, default=EXC["fade"], help="fade in and out, s (default %(default)s)")
    group.add_argument(
        "--centre",
        type=float,
        nargs=2,
        metavar=("Q1", "Q2"),
        default=EXC["centre"],
        help="posture at the start and end, rad (default: the paper's x0)",
    )
    group.add_argument(
        "--position-limit",
        type=float,
        default=EXC["position_limit"],
        help="largest |q - centre| per joint, rad (default %(default)s)",
    )
    group.add_argument(
        "--velocity-limit", type=float, default=EXC["velocity_limit"], help="rad/s (default %(default)s)"
    )
    group.add_argument(
        "--torque-limit",
        type=float,
        default=EXC["torque_limit"],
        help="largest inverse-dynamics torque per joint, N m (default %(default)s)",
    )
    _parameter_options(parser)
    parser.set_defaults(run=_trajectory)


def _trajectory(args) -> int:
    from . import par2
    from .io.measurements import write_table

    if args.output is None and args.plot is None:
        raise InputError("nothing to do: give --output FILE.csv and/or --plot FILE.png")
    if args.model == "fivebar":
        return _fivebar_excitation(args)
    if args.excitation:
        raise InputError("--excitation is the five-bar's: fastarm trajectory fivebar --excitation")
    params = _resolved_parameters(args)
    reference = par2.trajectory(
        0.0005 if args.dt is None else args.dt,
        start=args.start,
        end=args.end,
        max_velocity=args.v_max,
        max_acceleration=args.a_max,
        max_jerk=args.j_max,
        period=args.period,
        cycles=args.cycles,
        params=params,
    )
    report = reference.report
    print(
        f"move {report['move_duration'] * 1000:.2f} ms (minimum {report['minimum_move_duration'] * 1000:.2f} ms), "
        f"cond(J) {report['min_condition_number']:.3f}-{report['max_condition_number']:.3f}, "
        f"reach margin {report['reach_margin']:.3f} m"
    )
    if args.output:
        write_table(args.output, par2.TRAJECTORY_COLUMNS, reference.table())
        print(f"wrote {args.output} ({len(reference['t'])} rows)")
    if args.plot:
        from .plots import plot_par2_trajectory

        plot_par2_trajectory(reference, args.plot, params)
        print(f"wrote {args.plot}")
    return 0


def _fivebar_excitation(args) -> int:
    from . import fivebar_control

    if not args.excitation:
        raise InputError(
            "fastarm trajectory fivebar writes the identification excitation: add --excitation (the loop's "
            "sine and move are built in: fastarm control fivebar --trajectory sine|move)"
        )
    excitation = fivebar_control.excitation(
        dt=0.001 if args.dt is None else args.dt,
        params=_resolved_parameters(args),
        centre=args.centre,
        duration=args.duration,
        fundamental=args.fundamental,
        max_frequency=args.max_frequency,
        fade=args.fade,
        position_limit=args.position_limit,
        velocity_limit=args.velocity_limit,
        torque_limit=args.torque_limit,
    )
    peaks = excitation.peaks
    print(
        f"harmonics of {args.fundamental:g} Hz to {excitation.max_frequency:.3f} Hz (resonances "
        f"{excitation.resonances[0]:.3f}, {excitation.resonances[1]:.3f} Hz); peaks per joint: position "
        + ", ".join(f"{p:.3f}" for p in peaks["position"])
        + " rad, velocity "
        + ", ".join(f"{v:.3f}" for v in peaks["velocity"])
        + " rad/s, torque "
        + ", ".join(f"{u:.2f}" for u in peaks["torque"])
        + " N m"
    )
    if args.output:
        fivebar_control.write_reference(args.output, excitation.t, excitation.q_d)
        print(f"wrote {args.output} ({len(excitation.t)} rows)")
    if args.plot:
        from .plots import plot_fivebar_excitation

        plot_fivebar_excitation(excitation, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _add_control(commands) -> None:
    from . import fivebar_control

    defaults = fivebar_control._DEFAULTS
    parser = commands.add_parser(
        "control",
        help="run the five-bar tracking loop: a flexible-joint controller fed by a state source",
        description="Simulate the five-bar with elastic joints (RK4 at 0.1 ms) tracking a reference under a "
        "flexible-joint controller at the control rate (zero-order hold, torque limit), fed by a state source: "
        "the truth, or fastarm's EKF or UKF running online on the sensors' readings. Prints the link RMSE after "
        "2 s; --json writes every metric, --output the log (readable by fastarm estimate), --plot a figure. A run "
        "that goes unstable still exits 0 with stable: false.",
    )
    parser.add_argument("model", choices=["fivebar"], help="robot model")
    parser.add_argument(
        "--controller",
        default="feedback-linearization",
        choices=fivebar_control.CONTROLLERS,
        help="(default %(default)s)",
    )
    parser.add_argument("--states", default="ekf", choices=fivebar_control.STATE_SOURCES, help="(default %(default)s)")
    parser.add_argument(
        "--trajectory",
        default="sine",
        metavar="sine|move|FILE",
        help="sine per joint about the paper's x0, a rest-to-rest move, or a CSV file of t, q_d1, q_d2 (rad) fitted "
        "by a quintic spline, its derivatives to the 4th exact from the spline (default %(default)s)",
    )
    parser.add_argument(
        "--knot-spacing",
        type=float,
        default=defaults["reference_knot_spacing"],
        metavar="S",
        help="knot spacing of the spline fitted to a trajectory file, in s (default %(default)s)",
    )
    parser.add_argument(
        "--amplitude",
        type=float,
        default=defaults["amplitude"],
        help="sine amplitude, or the move's distance, in rad (default %(default)s)",
    )
    parser.add_argument(
        "--frequency", type=float, default=defaults["frequency"], help="sine frequency in Hz (default %(default)s)"
    )
    parser.add_argument(
        "--duration",
        type=float,
        help=f"run length in s (default {defaults['duration']:g}; for a trajectory file, its last time)",
    )
    parser.add_argument("--dt", type=float, default=defaults["dt"], help="control period in s (default %(default)s)")
    parser.add_argument(
        "--encoder-bits",
        type=int,
        default=defaults["encoder_bits"],
        help="link (and motor) encoder resolution, bits per revolution (default %(default)s)",
    )
    parser.add_argument(
        "--velocity-noise",
        type=_velocity_noise,
        default=defaults["velocity_noise"],
        metavar="SIGMA",
        help="link velocity sensor noise in rad/s, or 'none' for no velocity sensor (default %(default)s)",
    )
    parser.add_argument("--motor-encoders", action="store_true", help="the motors have encoders too")
    parser.add_argument(
        "--paper-sensors",
        action="store_true",
        help="the paper's sensor model (Gaussian noise of its R) instead of encoders",
    )
    parser.add_argument(
        "--torque-noise",
        type=float,
        default=0.0,
        metavar="FRACTION",
        help="white torque noise on the plant's input, a fraction of the reference's RMS torque",
    )
    parser.add_argument(
        "--parameter-error",
        type=float,
        default=0.0,
        metavar="E",
        help="the controller's and estimator's K, d and J off by up to ±E (relative, seeded)",
    )
    parser.add_argument(
        "--torque-limit", type=float, default=defaults["torque_limit"], help="torque limit in N m (default %(default)s)"
    )
    parser.add_argument(
        "--bandwidth",
        type=float,
        default=defaults["bandwidth"],
        help="lambda of feedback linearisation, rad/s (default %(default)s)",
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of the sensors' and the parameter draw (default 1)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the metrics and settings as JSON")
    parser.add_argument("--output", "-o", type=Path, metavar="LOG.csv", help="write the run's log")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="draw tracking error, torque, acceleration, jerk")
    _parameter_options(parser)
    parser.set_defaults(run=_control)


def _velocity_noise(text: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'none', got {text!r}") from None


def _control(args) -> int:
    import json

    from . import fivebar_control
    from .io.atomic import atomic_output

    duration = {} if args.duration is None else {"duration": args.duration}
    result = fivebar_control.run(
        args.controller,
        args.states,
        params=_resolved_parameters(args),
        trajectory=args.trajectory if args.trajectory in ("sine", "move") else Path(args.trajectory),
        reference_knot_spacing=args.knot_spacing,
        amplitude=args.amplitude,
        frequency=args.frequency,
        **duration,
        dt=args.dt,
        encoder_bits=args.encoder_bits,
        velocity_noise=args.velocity_noise,
        motor_encoders=args.motor_encoders,
        paper_sensors=args.paper_sensors,
        torque_noise=args.torque_noise,
        parameter_error=args.parameter_error,
        parameter_seed=args.seed,
        torque_limit=args.torque_limit,
        bandwidth=args.bandwidth,
        seed=args.seed,
    )
    m = result.metrics
    if m["link_rmse_rad"] is not None:
        rmse = f"{1e3 * m['link_rmse_rad']:.4f} mrad"
    else:
        rmse = "none (unstable)" if not m["stable"] else "none (the run ends before 2 s)"
    print(
        f"{args.controller} with {args.states}: link RMSE after 2 s {rmse}, max error "
        f"{1e3 * m['link_max_error_rad']:.4f} mrad, torque RMS {m['torque_rms']:.3f} N m, "
        f"{m['saturations']} saturations, {m['us_per_step']:.2f} us per step, stable: {str(m['stable']).lower()}"
    )
    if m["failure"]:
        print(f"  {m['failure']}")
    if args.json:
        with atomic_output(args.json) as stream:
            json.dump(fivebar_control.json_metrics(result), stream, indent=2)
        print(f"wrote {args.json}")
    if args.output:
        fivebar_control.write_log(args.output, result)
        print(f"wrote {args.output} ({len(result.t)} rows)")
    if args.plot:
        from .plots import plot_fivebar_control

        plot_fivebar_control(result, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _add_identify(commands) -> None:
    from . import identification

    parser = commands.add_parser(
        "identify",
        help="identify a robot's parameters from a log, with confidence intervals",
        description="Identify the five-bar's joint parameters (per joint: link inertia d, gravity moment c, stiffness "
        "K, motor inertia J, motor friction B) from a log of link encoders, motor encoders if any, and torques "
        "(columns t, q_l1, q_l2, [q_m1, q_m2], u1, u2; the torque held from its sample to the next), by least "
        "squares on the inverse model (with motor encoders) or on the link's 4th-order equation (without), with 95 "
        "%% intervals and a whiteness check of the residuals. Writes the identified values as a "
        "parameter file that --params of every command accepts. See docs/identification.md.",
    )
    parser.add_argument("model", choices=["fivebar", "par2"], help="robot model")
    parser.add_argument("log", type=Path, help="log: .csv, .parquet, or a ROS 2 bag (its folder, a .db3 or .mcap file)")
    parser.add_argument(
        "--sensors",
        choices=identification.SENSOR_SETS,
        help="sensor set: two-encoder (link and motor encoders) or link-only (link encoders, the paper's sensors) "
        "(default: two-encoder when the log has motor encoder columns, else link-only)",
    )
    parser.add_argument(
        "--method",
        choices=identification.METHODS,
        default=identification.DEFAULT_METHOD,
        help="ls, wls (weighted per equation), iv (instrumental variables) or output-error (five-bar with motor "
        "encoders: the weighted fit refined by simulating the model against the log) (default %(default)s)",
    )
    parser.add_argument(
        "--cutoff", type=float, metavar="HZ", help="derivative filter cut-off (default: the rule, from the data)"
    )
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the result as JSON")
    parser.add_argument("--output", "-o", type=Path, metavar="PARAMS.toml", help="write the identified parameters")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="draw measured vs predicted torque, intervals")
    parser.add_argument(
        "--validate",
        type=Path,
        metavar="OTHER_LOG",
        help="predict the torques of a second log with the identified and with the default parameters",
    )
    _bag_options(parser)
    _parameter_options(parser)
    parser.set_defaults(run=_identify)


def _identify(args) -> int:
    from . import identification

    params = _resolved_parameters(args)
    if args.model == "par2":
        return _identify_par2(args, params)
    log = identification.read_fivebar_log(
        args.log, topic=args.topic, joints=args.joints, motor_joints=args.motor_joints
    )
    result = identification.identify(
        args.model, log, sensors=args.sensors, method=args.method, cutoff=args.cutoff, params=params
    )
    result = dataclasses.replace(result, source=str(args.log))
    _print_filter(result)
    for name, entries in result.parameters.items():
        cells = ", ".join(f"{p} = {e['value']:.6g} ± {1.96 * e['std']:.2g}" for p, e in entries.items())
        print(f"  {name}: {cells} (95 %)")
    for i, fit in enumerate(result.joints):
        for equation in fit["equations"]:
            white = equation["whiteness"]["p_value"]
            print(
                f"  joint{i + 1} {equation['name']} equation: residual RMS {equation['residual_rms']:.4g} N m, "
                f"whiteness p = {white:.3g}"
                + (" (correlated residuals: the intervals are approximate)" if white < 0.01 else "")
            )
    _identify_outputs(args, result, log, params)
    return 0


def _identify_outputs(args, result, log, params: dict[str, float]) -> None:
    """--validate, --json, --output and --plot of `fastarm identify`, for either model."""
    import json

    from . import identification
    from .io.atomic import atomic_output

    summary = result.json()
    if args.validate:
        check = identification.validate(result, args.validate, params=params, topic=args.topic, joints=args.joints)
        summary["validation"] = check
        print(
            f"  validation on {args.validate}: normalised RMS torque error "
            + ", ".join(
                f"joint{i + 1} {100 * a:.2f} % (default parameters {100 * b:.2f} %)"
                for i, (a, b) in enumerate(zip(check["identified"], check["default"], strict=True))
            )
        )
    if args.json:
        with atomic_output(args.json) as stream:
            json.dump(summary, stream, indent=2)
        print(f"wrote {args.json}")
    if args.output:
        identification.write_params(args.output, result)
        print(f"wrote {args.output}")
    if args.plot:
        from .plots import plot_identification

        cutoff = result.filter["cutoff_hz"]
        identified = result.model_params(params)
        prediction = identification.predict_torque(log, identified, model=result.model, cutoff=cutoff)
        plot_identification(result, prediction, identification.reference_values(result.model, params), args.plot)
        print(f"wrote {args.plot}")


def _print_filter(result) -> None:
    f = result.filter
    print(
        f"{result.model}, {result.sensors}, {result.method}: Butterworth order {f['order']} forward and backward at "
        f"{f['cutoff_hz']:.3f} Hz, every {f['decimation']} samples kept"
    )


def _identify_par2(args, params: dict[str, float]) -> int:
    from . import identification

    unused = [name for name in ("sensors", "topic", "joints", "motor_joints") if getattr(args, name) is not None]
    if unused:
        raise InputError(f"identify par2: --{', --'.join(unused)} apply to the five-bar only")
    log = identification.read_par2_log(args.log)
    result = identification.identify("par2", log, method=args.method, cutoff=args.cutoff, params=params)
    result = dataclasses.replace(result, source=str(args.log))
    _print_filter(result)
    for name, entry in result.parameters.items():
        print(f"  {name} = {entry['value']:.6g} ± {1.96 * entry['std']:.2g} (95 %, {entry['rel_std_pct']:.2f} % 1σ)")
    named = result.params()
    print("  as parameters (M2 as given): " + ", ".join(f"{k} = {v:.6g}" for k, v in named.items()))
    _identify_outputs(args, result, log, params)
    return 0


def _add_params(commands) -> None:
    parser = commands.add_parser(
        "params",
        help="list a model's parameters with units, defaults and sources",
        description="List the parameters of a model: name, value, unit and meaning. With --params or --set, "
        "the values shown are the resolved ones (and invalid overrides are reported).",
    )
    parser.add_argument("model", choices=["fivebar", "par2", "robot"], help="robot model (robot: an arm from --robot)")
    _robot_options(parser)
    _parameter_options(parser)
    parser.set_defaults(run=_params)


def _params(args) -> int:
    from . import par2

    if args.model == "robot":
        return _params_robot(args)
    resolved = _resolved_parameters(args)
    table = par2.parameter_table() if args.model == "par2" else fivebar.parameter_table()
    # Link constants not given are derived from the link data: shown with their values.
    derived = fivebar.constants(resolved) if args.model == "fivebar" else {}
    for name, unit, description, _default in table:
        if name in resolved:
            print(f"{name:>5} = {resolved[name]:<10.6g} {unit:<10} {description}")
        else:
            print(f"{name:>5} = {derived[name]:<10.6g} {unit:<10} derived from the link data; may be given instead")
    return 0


def _params_robot(args) -> int:
    arm = _robot(args, required_for="params robot")
    print(f"{arm.name}: {arm.kind} arm, {arm.dof} joints from '{arm.root_link}' to '{arm.tip_link}' ({arm.file})")
    if arm.locked:
        print("locked: " + ", ".join(f"{name} = {q:g}" for name, q in arm.locked.items()))
    print(f"gravity {arm.gravity} m/s^2")
    elasticity = arm.elasticity or {}
    for joint in arm.joint_names:
        entry = elasticity.get(joint)
        values = "" if entry is None else "  " + ", ".join(f"{key} = {value:g}" for key, value in entry.items())
        print(f"  {joint}{values}")
    print(f"states: {', '.join(arm.state_names)}")
    print(f"measurements (log columns, each optional): {', '.join(arm.measurement_names)}")
    print(f"inputs: {', '.join(arm.input_names)}")
    print(f"filter: RK4 sub-steps per 1 ms step: {arm.substeps(1e-3)}; R read from the log's readings by default")
    return 0


if __name__ == "__main__":
    sys.exit(main())
