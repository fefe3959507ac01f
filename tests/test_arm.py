"""An arm from its URDF through everything (issue #18): `fastarm.simulate` and
`fastarm.estimate` with a `fastarm.robot.Robot`, the `simulate robot`, `estimate --robot` and
`params robot` commands, and their errors. The robot is the three-joint arm the project ships
(examples/robots)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fastarm
from fastarm import robot

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "robots"
URDF, ELASTICITY = EXAMPLES / "arm3.urdf", EXAMPLES / "arm3_elasticity.toml"
FASTARM = Path(sys.executable).parent / "fastarm"
JOINTS = ["waist", "shoulder", "elbow"]


def run(*args):
    return subprocess.run([str(FASTARM), *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def elastic() -> robot.Robot:
    return robot.load(URDF, elasticity=ELASTICITY)


@pytest.fixture(scope="module")
def simulated(elastic):
    return fastarm.simulate(elastic, duration=3.0, seed=4)


def test_the_robot_names_its_model_by_joint(elastic):
    rigid = robot.load(URDF)
    assert (rigid.kind, elastic.kind) == ("rigid", "elastic")
    assert rigid.state_names == [f"{f}_{j}" for f in ("q", "dq", "d") for j in JOINTS]
    assert elastic.measurement_names == [f"{f}_{j}" for f in ("q", "q_m", "dq", "dq_m", "tau_sensor") for j in JOINTS]
    assert elastic.input_names == [f"tau_{j}" for j in JOINTS]
    assert "dddq_elbow" in elastic.output_names and "dddq_elbow" not in rigid.output_names


def test_the_filters_sub_steps_follow_the_springs(elastic):
    assert robot.load(URDF).substeps(0.5) == 1
    one = elastic.substeps(1.0)
    assert one > 100  # 20 RK4 steps per period of springs ringing at tens of Hz
    assert elastic.substeps(2.0) in (2 * one - 1, 2 * one)
    assert elastic.substeps(1e-6) == 1
    with pytest.raises(fastarm.InputError, match="dt = 0"):
        elastic.substeps(0.0)


def test_the_simulation_quantises_the_encoders_and_repeats_with_its_seed(elastic, simulated):
    count = 2 * np.pi / 2**16
    measured, truth = simulated.column("q_m_shoulder"), simulated.column("true_q_m_shoulder")
    assert np.all(np.abs(measured - truth) <= count / 2 + 1e-15)
    np.testing.assert_allclose(measured / count, np.round(measured / count), atol=1e-6)
    assert simulated.t.size == 3001 and simulated.measurements.shape == (3001, 15)
    assert np.isnan(simulated.measurements[:, 6:]).all()  # no velocity or torque sensors
    again = fastarm.simulate(elastic, duration=3.0, seed=4)
    np.testing.assert_array_equal(again.table, simulated.table)


def test_the_ekf_estimates_acceleration_and_jerk(elastic, simulated):
    result = fastarm.estimate(
        elastic, "ekf", t=simulated.t, z=simulated.measurements, u=simulated.inputs, init="first-measurement"
    )
    assert result.names == tuple(elastic.output_names)
    late = simulated.t > 1.0
    for joint in JOINTS:
        for quantity, bound in (("ddq", 0.05), ("dddq", 0.15)):
            truth = simulated.column(f"true_{quantity}_{joint}")[late]
            error = result.estimate(f"{quantity}_{joint}")[late] - truth
            assert np.sqrt(np.mean(error**2) / np.mean(truth**2)) < bound, (joint, quantity)
    assert result.diagnostics["repairs"] == 0
    assert result.settings["formulation"] == "elastic" and result.settings["robot"] == "arm3"


def test_the_default_r_is_read_from_the_log(elastic):
    # 12-bit encoders and velocity sensors: R from the readings, not the 16-bit rule.
    log = fastarm.simulate(elastic, duration=3.0, seed=5, link_bits=12, motor_bits=12, velocity_std=0.02)
    rows = dict(t=log.t, z=log.measurements, u=log.inputs, init="first-measurement")
    learned = fastarm.estimate(elastic, "ekf", **rows)
    variances = np.diag(np.asarray(learned.settings["R"]))
    count = 2 * np.pi / 2**12
    np.testing.assert_allclose(variances[:6], count**2 / 12, rtol=1e-6)
    np.testing.assert_allclose(np.sqrt(variances[6:12]), 0.02, rtol=0.2)
    sixteen_bit = np.diag(
        np.asarray(
            fastarm.estimate(elastic, "ekf", t=log.t[:2], z=log.measurements[:2], u=log.inputs[:2]).settings["R"]
        )
    )
    assert sixteen_bit[0] == pytest.approx((2 * np.pi / 2**16) ** 2 / 12)  # too few rows to read: the rule
    fixed = fastarm.estimate(elastic, "ekf", R=sixteen_bit[:6].tolist() + list(variances[6:]), **rows)
    late = log.t > 1.0

    def error(result, quantity):
        return np.sqrt(
            np.mean(
                [
                    np.mean((result.estimate(f"{quantity}_{j}")[late] - log.column(f"true_{quantity}_{j}")[late]) ** 2)
                    for j in JOINTS
                ]
            )
        )

    for quantity in ("ddq", "dddq"):
        assert error(learned, quantity) < error(fixed, quantity), quantity


def test_a_reference_file_is_tracked(tmp_path):
    rigid = robot.load(URDF)
    t = np.linspace(0.0, 2.0, 201)
    rows = np.column_stack([t, *(0.2 * np.sin(np.pi * t + k) for k in range(3))])
    path = tmp_path / "reference.csv"
    np.savetxt(path, rows, delimiter=",", header="t,q_d_waist,q_d_shoulder,q_d_elbow", comments="")
    simulation = fastarm.simulate(rigid, trajectory=path, duration=2.0)
    np.testing.assert_allclose(simulation.column("true_q_elbow"), 0.2 * np.sin(np.pi * simulation.t + 2), atol=2e-3)


def test_wrong_inputs_are_named(elastic):
    with pytest.raises(fastarm.InputError, match="u is required"):
        fastarm.estimate(elastic, "ekf", t=[0.0, 0.001], z=np.zeros((2, 15)))
    with pytest.raises(fastarm.InputError, match="formulation 'consistent' for a elastic arm"):
        fastarm.estimate(elastic, "ekf", "consistent", t=[0.0], z=np.zeros((1, 15)), u=np.zeros(3))
    with pytest.raises(fastarm.InputError, match=r"z must have shape \(1, 15\)"):
        fastarm.estimate(elastic, "ekf", t=[0.0], z=np.zeros((1, 4)), u=np.zeros(3))
    with pytest.raises(fastarm.InputError, match="no column"):
        fastarm.simulate(elastic, duration=0.01).column("q_l1")


def test_the_commands_simulate_and_estimate_an_arm(tmp_path):
    log, estimate = tmp_path / "log.csv", tmp_path / "estimate.csv"
    robot_options = ["--robot", URDF, "--elasticity", ELASTICITY]
    done = run("simulate", "robot", *robot_options, "--duration", "1", "--output", log)
    assert done.returncode == 0, done.stderr
    assert "1001 rows" in done.stdout
    done = run("estimate", log, *robot_options, "--output", estimate)
    assert done.returncode == 0, done.stderr
    header = estimate.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "q_waist", "q_waist_std"] and "dddq_elbow_std" in header and header[-1] == "nis"
    table = np.loadtxt(estimate, delimiter=",", skiprows=1)
    assert table.shape == (1001, len(header)) and np.isfinite(table).all()
    done = run("params", "robot", *robot_options)
    assert done.returncode == 0 and "elastic arm, 3 joints" in done.stdout and "stiffness = 800" in done.stdout
    assert f"sub-steps per 1 ms step: {robot.load(URDF, elasticity=ELASTICITY).substeps(1e-3)}" in done.stdout


def test_the_commands_say_what_is_missing(tmp_path):
    done = run("simulate", "robot", "--output", tmp_path / "log.csv")
    assert done.returncode == 2 and "needs --robot FILE.urdf" in done.stderr
    log = tmp_path / "log.csv"
    assert run("simulate", "robot", "--robot", URDF, "--duration", "0.1", "--output", log).returncode == 0
    columns = log.read_text().splitlines()[0].split(",")
    broken = tmp_path / "broken.csv"
    keep = [i for i, c in enumerate(columns) if c != "tau_elbow"]
    rows = [",".join(line.split(",")[i] for i in keep) for line in log.read_text().splitlines()]
    broken.write_text("\n".join(rows) + "\n")
    done = run("estimate", broken, "--robot", URDF, "--output", tmp_path / "estimate.csv")
    assert done.returncode == 2 and "tau_elbow" in done.stderr
    assert not (tmp_path / "estimate.csv").exists()
    done = run("estimate", log, "--elasticity", ELASTICITY, "--output", tmp_path / "estimate.csv")
    assert done.returncode == 2 and "go with --robot" in done.stderr


def test_a_bag_is_read_by_the_joints_names(tmp_path):
    from fastarm.io import write_log
    from test_log_formats import joint_state, write_bag

    rigid = robot.load(URDF)
    simulation = fastarm.simulate(rigid, duration=0.5, velocity_std=0.01, seed=2)
    q = np.column_stack([simulation.column(f"q_{j}") for j in JOINTS])
    dq = np.column_stack([simulation.column(f"dq_{j}") for j in JOINTS])
    ns = np.round(simulation.t * 1e9).astype(np.int64)
    names = ["gripper", *reversed(JOINTS)]
    messages = [
        joint_state(int(ns[k]), names, (0.0, *q[k, ::-1]), (0.0, *dq[k, ::-1]), (0.0, *simulation.inputs[k, ::-1]))
        for k in range(ns.size)
    ]
    bag = write_bag(tmp_path / "arm_bag", "mcap", messages)
    from_bag, from_csv, log = tmp_path / "bag.csv", tmp_path / "csv.csv", tmp_path / "log.csv"
    write_log(log, list(simulation.columns), simulation.table)
    assert run("estimate", bag, "--robot", URDF, "--output", from_bag).returncode == 0
    assert run("estimate", log, "--robot", URDF, "--output", from_csv).returncode == 0
    a, b = (np.loadtxt(path, delimiter=",", skiprows=1) for path in (from_bag, from_csv))
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    done = run("estimate", bag, "--robot", URDF, "--joints", "waist,shoulder", "--output", tmp_path / "x.csv")
    assert done.returncode == 2 and "x.csv" not in str(list(tmp_path.iterdir()))
