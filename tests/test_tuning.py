"""Noise covariances learned from a log (`fastarm tune`, `fastarm.tune`), applied by
`fastarm estimate --noise`: on a robot the filter does not know, the learned Q and R beat the
paper's on acceleration and jerk, and the whole CLI path works as a user runs it."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import fastarm
from fastarm.experiments import tuning_study
from fastarm.io import noise
from fastarm.io.measurements import write_table

FASTARM = Path(sys.executable).parent / "fastarm"


@pytest.fixture(scope="module")
def unknown_robot():
    """Draw 1 of the study: parameters ±10 % off, an unmodelled motor torque, better sensors."""
    d = tuning_study.draw(1)
    return d, {"t": d.simulation.t, "z": d.simulation.measurements, "u": d.nominal_input}


@pytest.fixture(scope="module")
def learned(unknown_robot):
    _, log = unknown_robot
    return fastarm.tune("fivebar", "ekf", "consistent", structure="physical", **log)


def test_learned_noise_beats_the_papers_on_a_robot_the_filter_does_not_know(unknown_robot, learned):
    d, log = unknown_robot
    paper = fastarm.estimate("fivebar", "ekf", "consistent", **log)
    forward = fastarm.estimate("fivebar", "ekf", "consistent", **log, Q=learned.Q, R=learned.R)
    smoothed = fastarm.estimate("fivebar", "ekf", "consistent", **log, Q=learned.Q, R=learned.R, smooth=True)
    base = tuning_study._rmse(d.simulation, paper)
    for name, result, target in (("forward", forward, 0.7), ("smoothed", smoothed, 0.5)):
        rmse = tuning_study._rmse(d.simulation, result)
        ratios = {q: rmse[q] / base[q] for q in tuning_study.DERIVED}
        assert max(ratios.values()) <= target, (name, ratios)
    # The measurement noise is learned close to the sensors' own (1°, 0.5 rad/s), which the
    # paper's R (5°, 2 rad/s) overstates; the likelihood rises, the NIS comes to its expected 4.
    angle, velocity = tuning_study.SENSOR_STD
    learned_std = np.sqrt(np.diag(learned.R))
    np.testing.assert_allclose(learned_std, [angle, angle, velocity, velocity], rtol=0.1)
    assert learned.after["log_likelihood"] > learned.before["log_likelihood"]
    assert abs(learned.after["mean_nis"] - 4.0) < 0.2 < abs(learned.before["mean_nis"] - 4.0)
    assert learned.converged and np.all(np.diff(learned.convergence) <= 0)


def test_the_cli_learns_writes_a_noise_file_and_estimate_applies_it(tmp_path, unknown_robot, learned):
    d, _ = unknown_robot
    log = tmp_path / "log.csv"
    _write_log(log, d)
    out = tmp_path / "noise.toml"
    result = subprocess.run(
        [
            str(FASTARM),
            "tune",
            str(log),
            "--filter",
            "ekf",
            "-o",
            str(out),
            "--json",
            str(tmp_path / "t.json"),
            "--plot",
            str(tmp_path / "t.png"),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "log-likelihood" in result.stdout and "w_m1" in result.stdout
    document = tomllib.loads(out.read_text())
    assert document["formulation"] == "consistent" and document["learned"]["structure"] == "physical"
    np.testing.assert_allclose(np.array(document["process_noise"]), learned.Q, rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(np.array(document["measurement_noise"]), learned.R, rtol=1e-9)
    summary = json.loads((tmp_path / "t.json").read_text())
    assert [v["name"] for v in summary["variance"]] == [v["name"] for v in learned.variances]
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
    estimated = tmp_path / "est.csv"
    result = subprocess.run(
        [str(FASTARM), "estimate", str(log), "--filter", "ekf", "--noise", str(out), "-o", str(estimated)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    table = np.genfromtxt(estimated, delimiter=",", names=True)
    direct = fastarm.estimate(
        "fivebar",
        "ekf",
        "consistent",
        t=d.simulation.t,
        z=d.simulation.measurements,
        u=d.nominal_input,
        **noise.read_noise(out).settings(),
    )
    np.testing.assert_allclose(table["dddq_l2"], direct.estimate("dddq_l2"), rtol=1e-9, atol=1e-9)


def _write_log(path, d):
    """The log a user would have: measurements and the torques the controller commanded (the
    nominal ones; the disturbance is unmodelled)."""
    header = ("t", *fastarm.fivebar.MEASUREMENT_COLUMNS, "u1", "u2")
    write_table(path, header, np.column_stack([d.simulation.t, d.simulation.measurements, d.nominal_input]))


def test_the_diagonal_structure_and_a_noise_file_with_diagonals(tmp_path, unknown_robot):
    _, log = unknown_robot
    short = {k: v[:200] for k, v in log.items()}
    result = fastarm.tune("fivebar", "ekf", "consistent", structure="diagonal", max_evaluations=400, **short)
    assert [v["name"] for v in result.variances][:8] == list(fastarm.fivebar.QUANTITIES[:8])
    assert result.after["log_likelihood"] >= result.before["log_likelihood"]
    path = tmp_path / "n.toml"
    path.write_text('formulation = "consistent"\nmeasurement_noise_diagonal = [1e-4, 1e-4, 0.25, 0.25]\n')
    read = noise.read_noise(path)
    assert read.Q is None and read.P0 is None
    np.testing.assert_array_equal(read.R, np.diag([1e-4, 1e-4, 0.25, 0.25]))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("formulation = 'consistent'\nprocess_nois = [1]\n", "unknown key(s) process_nois"),
        ("process_noise_diagonal = [1.0]\n", "'formulation'"),
        ("formulation = 'consistent'\n", "gives no matrix"),
        ("formulation = 'consistent'\nprocess_noise = [[1.0, 2.0]]\n", "must be a square matrix"),
        ("formulation = 'consistent'\nmeasurement_noise_diagonal = [1.0, nan]\n", "not finite"),
        ("formulation = 'consistent'\nprocess_noise = [[1.0]]\nprocess_noise_diagonal = [1.0]\n", "not both"),
        ("formulation = [", "not a TOML file"),
    ],
)
def test_a_bad_noise_file_is_one_clear_error(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(fastarm.DataError, match="bad.toml") as error:
        noise.read_noise(path)
    assert message in str(error.value)


def test_the_cli_refuses_mixed_or_mismatched_noise_settings(tmp_path, unknown_robot):
    d, _ = unknown_robot
    log = tmp_path / "log.csv"
    _write_log(log, d)
    file = tmp_path / "n.toml"
    file.write_text('formulation = "paper"\nmeasurement_noise_diagonal = [1e-4, 1e-4, 0.25, 0.25]\n')
    out = tmp_path / "est.csv"
    for extra, message in (
        (["--r-diag", "1,1,1,1"], "--noise gives the covariances: leave out --r-diag"),
        ([], "is for the paper formulation, the log runs the consistent one"),
    ):
        result = subprocess.run(
            [str(FASTARM), "estimate", str(log), "--noise", str(file), "-o", str(out), *extra],
            capture_output=True,
            text=True,
        )
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert not out.exists()
    result = subprocess.run(
        [str(FASTARM), "tune", str(log), "--structure", "block", "-o", str(tmp_path / "x.toml")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "invalid choice: 'block'" in result.stderr
