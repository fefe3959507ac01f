"""PAR2 from Python and the CLI: parameters, the Table I trajectory, errors."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fastarm
from fastarm import par2
from fastarm.io import read_measurements

FASTARM = Path(sys.executable).parent / "fastarm"


def test_table_i_trajectory_reaches_its_limits_exactly_and_rests_at_stops():
    reference = par2.trajectory()
    speed = np.hypot(reference["dx"], reference["dz"])
    acceleration = np.hypot(reference["ddx"], reference["ddz"])
    assert speed.max() == pytest.approx(8.0, rel=1e-9) and acceleration.max() == pytest.approx(196.2, rel=1e-9)
    assert reference["t"][-1] == pytest.approx(1.2)
    assert reference.report["move_duration"] <= 1.05 * reference.report["minimum_move_duration"]
    assert 1.5 <= reference.report["min_condition_number"] <= reference.report["max_condition_number"] <= 1.7
    for arrival in reference.arrival_times:
        index = np.searchsorted(reference["t"], arrival + 0.01)
        assert speed[index] == 0.0 and reference["dq1"][index] == 0.0


def test_joint_references_are_consistent_with_the_geometry():
    reference = par2.trajectory(dt=0.01)
    for k in range(0, len(reference["t"]), 7):
        platform = par2.pose(reference["q1"][k], reference["q2"][k])[4]
        np.testing.assert_allclose(platform, [reference["x"][k], reference["z"][k]], atol=1e-12)


def test_parameters_name_their_source_and_reject_bad_values():
    table = {row[0]: row[2] for row in par2.parameter_table()}
    assert "paper" in table["r"] and "ours" in table["d"]
    assert par2.parameters(M_p=0.05)["M_p"] == 0.05
    with pytest.raises(fastarm.ParameterError, match="'M_q'"):
        par2.parameters(M_q=1.0)
    with pytest.raises(fastarm.ParameterError, match="'L'"):
        par2.parameters(L=-0.4)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"end": (2.0, -0.95)}, fastarm.GeometryError, "reach"),
        ({"max_velocity": 0.0}, fastarm.InputError, "velocity"),
        ({"max_acceleration": -1.0}, fastarm.InputError, "acceleration"),
        ({"period": 0.2}, fastarm.InputError, "period"),
        ({"cycles": 0}, fastarm.InputError, "cycles"),
        ({"start": (-0.5, -0.503), "end": (0.2, -0.503)}, fastarm.GeometryError, "serial singularity"),
    ],
)
def test_bad_trajectories_raise_named_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        par2.trajectory(**kwargs)


def run(*args):
    return subprocess.run([str(FASTARM), *map(str, args)], capture_output=True, text=True, timeout=120)


def test_trajectory_cli_writes_the_documented_columns_and_plot(tmp_path):
    out, figure = tmp_path / "traj.csv", tmp_path / "traj.png"
    result = run("trajectory", "par2", "--output", out, "--plot", figure)
    assert result.returncode == 0, result.stderr
    assert out.read_text().splitlines()[0] == ",".join(par2.TRAJECTORY_COLUMNS)
    table = read_measurements(out, measurement_columns=par2.TRAJECTORY_COLUMNS[1:], input_columns=())
    np.testing.assert_array_equal(table.z, par2.trajectory().table()[:, 1:])
    assert figure.read_bytes()[:4] == b"\x89PNG"
    assert run("trajectory", "par2", "--help").returncode == 0


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--end", "2", "-0.95"], "reach"),
        (["--a-max", "0"], "acceleration"),
        (["--set", "l=-1"], "'l'"),
        ([], "nothing to do"),
    ],
)
def test_trajectory_cli_errors_exit_2(tmp_path, args, match):
    output = [] if not args else ["--output", tmp_path / "t.csv"]
    result = run("trajectory", "par2", *output, *args)
    assert result.returncode == 2 and match in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("kwargs", [{"dt": 1e-15}, {"cycles": 10**12}])
def test_requests_that_would_not_fit_in_memory_are_input_errors(kwargs):
    with pytest.raises(fastarm.InputError, match="samples|memory"):
        par2.trajectory(**kwargs)


def test_a_simulation_that_would_not_fit_in_memory_is_an_input_error():
    with pytest.raises(fastarm.InputError, match="samples"):
        fastarm.simulate(duration=1e12, dt=1e-3)
