"""The ``fastarm`` command line. Every subcommand has ``--help``; errors are one line on
stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__, fivebar
from .errors import FastarmError

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except FastarmError as error:
        print(f"fastarm: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"fastarm: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fastarm: interrupted", file=sys.stderr)
        return 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fastarm",
        description="State estimation and control of fast and flexible robot manipulators.",
    )
    parser.add_argument("--version", action="version", version=f"fastarm {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    _add_simulate(commands)
    _add_params(commands)
    return parser


def _parameter_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE.toml", help="TOML file of parameter overrides (name = number)")
    parser.add_argument(
        "--set", metavar="NAME=VALUE", action="append", default=[], type=_assignment,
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


def _resolved_parameters(args) -> dict[str, float]:
    return fivebar.parameters(args.params, **dict(args.set))


def _add_simulate(commands) -> None:
    paper = fivebar.PAPER
    parser = commands.add_parser(
        "simulate",
        help="simulate a robot's truth and noisy sensors to a CSV file",
        description="Simulate the five-bar's truth (RK4, 1 ms substeps) and its noisy position and "
        "velocity sensors (the paper's R), and write one CSV: t, the measurements q_l1,q_l2,dq_l1,dq_l2, "
        "the inputs u1,u2, then the true_* columns.",
    )
    parser.add_argument("model", choices=["fivebar"], help="robot model")
    parser.add_argument("--duration", type=float, default=paper["duration"], help="length of the run in s (default %(default)s)")
    parser.add_argument("--dt", type=float, default=paper["sample_period"], help="sampling period in s (default %(default)s)")
    parser.add_argument("--seed", type=int, default=1, help="measurement noise seed (default %(default)s)")
    parser.add_argument("--u", type=float, nargs=2, metavar=("U1", "U2"), default=paper["input"],
                        help="constant input torques in N m (default: the paper's 2 5)")
    parser.add_argument("--output", "-o", required=True, type=Path, help="CSV file to write")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="also draw angle, velocity, acceleration and jerk")
    _parameter_options(parser)
    parser.set_defaults(run=_simulate)


def _simulate(args) -> int:
    from .io.measurements import write_simulation

    simulation = fivebar.simulate(args.duration, args.dt, args.seed, args.u, params=_resolved_parameters(args))
    write_simulation(args.output, simulation)
    print(f"wrote {args.output} ({len(simulation.t)} rows, t = 0 to {simulation.t[-1]:.3f} s)")
    if args.plot:
        from .plots import plot_fivebar_simulation

        plot_fivebar_simulation(simulation, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _add_params(commands) -> None:
    parser = commands.add_parser(
        "params",
        help="list a model's parameters with units, defaults and sources",
        description="List the parameters of a model: name, value, unit and meaning. With --params or --set, "
        "the values shown are the resolved ones (and invalid overrides are reported).",
    )
    parser.add_argument("model", choices=["fivebar"], help="robot model")
    _parameter_options(parser)
    parser.set_defaults(run=_params)


def _params(args) -> int:
    resolved = _resolved_parameters(args)
    for name, unit, description, _default in fivebar.parameter_table():
        print(f"{name:>5} = {resolved[name]:<10.6g} {unit:<10} {description}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
