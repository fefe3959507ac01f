"""The fastarm command line as a user runs it: the installed console script."""

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fastarm import cli
from fastarm.io import read_measurements

FASTARM = Path(sys.executable).parent / "fastarm"


def run(*args, cwd=None):
    return subprocess.run([str(FASTARM), *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=120)


def _commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """``path`` and every command and subcommand below it, from the parser itself."""
    found = [path]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, subparser in action.choices.items():
                found += _commands(subparser, (*path, name))
    return found


COMMANDS = _commands(cli._parser())


def test_the_command_walk_finds_the_subcommands():
    assert len(COMMANDS) > 1 and {("simulate",), ("estimate",), ("bench",), ("sweep",)} <= set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS, ids=lambda command: " ".join(("fastarm", *command)))
def test_every_command_has_help(command):
    result = run(*command, "--help")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(" ".join(("usage: fastarm", *command))), result.stdout[:200]


def test_version():
    result = run("--version")
    assert result.returncode == 0 and result.stdout.startswith("fastarm ")


def test_simulate_writes_the_documented_csv_and_plot(tmp_path):
    out, figure = tmp_path / "run.csv", tmp_path / "run.png"
    result = run(
        "simulate", "fivebar", "--duration", "10", "--dt", "0.014", "--seed", "1", "--output", out, "--plot", figure
    )
    assert result.returncode == 0, result.stderr
    log = read_measurements(out)
    assert len(log.t) == 715 and log.t[-1] == pytest.approx(9.996)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = tmp_path / "again.csv"
    run("simulate", "fivebar", "--duration", "10", "--seed", "1", "--output", again)
    assert out.read_bytes() == again.read_bytes()


def test_parameter_overrides_reach_the_simulation(tmp_path):
    params = tmp_path / "p.toml"
    params.write_text("K1 = 300\n")
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run("simulate", "fivebar", "--duration", "1", "--output", a).returncode == 0
    assert run("simulate", "fivebar", "--duration", "1", "--params", params, "--output", b).returncode == 0
    assert not np.allclose(read_measurements(a).extra["true_q_l1"], read_measurements(b).extra["true_q_l1"])
    listed = run("params", "fivebar", "--params", params, "--set", "K2=250")
    assert "K1 = 300" in listed.stdout and "K2 = 250" in listed.stdout


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["simulate", "fivebar", "--set", "K9=1", "--output", "{tmp}/x.csv"], "unknown fivebar parameter 'K9'"),
        (["simulate", "fivebar", "--dt", "-1", "--output", "{tmp}/x.csv"], "dt = -1.0"),
        (["simulate", "fivebar", "--output", "{tmp}/missing/x.csv"], "does not exist"),
        (
            ["simulate", "fivebar", "--params", "{tmp}/absent.toml", "--output", "{tmp}/x.csv"],
            "cannot read parameter file",
        ),
        (["simulate", "fivebar", "--set", "K1", "--output", "{tmp}/x.csv"], "expected NAME=NUMBER"),
        (["simulate", "scara", "--output", "{tmp}/x.csv"], "invalid choice"),
    ],
)
def test_errors_are_one_line_with_exit_code_2_and_no_output(tmp_path, args, match):
    result = run(*[a.format(tmp=tmp_path) for a in args])
    assert result.returncode == 2
    assert match in result.stderr and "Traceback" not in result.stderr and "panicked" not in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("fastarm")
    assert not (tmp_path / "x.csv").exists()
