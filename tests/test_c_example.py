"""The C example (examples/c, built by `make c-example`) gives exactly the Python API's
estimates: one core behind both."""

import subprocess
from io import StringIO
from pathlib import Path

import numpy as np
import pytest

import fastarm
from fastarm.io import write_simulation

EXAMPLE = Path(__file__).parents[1] / "target" / "c" / "estimate_csv"


@pytest.mark.parametrize(("name", "formulation"), [("ukf", "consistent"), ("ekf", "paper"), ("ukf-additive", "paper")])
def test_c_example_equals_python(tmp_path, name, formulation):
    assert EXAMPLE.exists(), "build it with `make c-example` (make test does)"
    sim = fastarm.simulate(duration=3.0, seed=5)
    z = sim.measurements.copy()
    z[7, 1] = np.nan
    sim = fastarm.fivebar.FiveBarSimulation(sim.t, z, sim.inputs, sim.truth, sim.snap, sim.parameters, sim.seed)
    path = tmp_path / "run.csv"
    write_simulation(path, sim)
    result = subprocess.run([str(EXAMPLE), str(path), name, formulation], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    printed = np.loadtxt(StringIO(result.stdout), delimiter=",", skiprows=1)
    expected = fastarm.estimate("fivebar", name, formulation, t=sim.t, z=z, u=sim.inputs)
    np.testing.assert_array_equal(printed[:, 0], sim.t)
    np.testing.assert_array_equal(printed[:, 1:], expected.estimates)


def test_c_example_reports_bad_rows(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,q_l1,q_l2,dq_l1,dq_l2\n0,1,2,3,4\n0,1,2,3,4\n")
    result = subprocess.run([str(EXAMPLE), str(path)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "line 3" in result.stderr and "not greater" in result.stderr
