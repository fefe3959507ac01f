"""fastarm.robot: any serial arm from its URDF, through the Python API, against the committed
Pinocchio fixtures (tests/fixtures/rigid_body/*.json) and, when it is installed, Pinocchio itself."""

import json
from pathlib import Path

import numpy as np
import pytest

import fastarm
from fastarm import robot

FIXTURES = Path(__file__).parent / "fixtures" / "rigid_body"
ROBOTS = ["ur5", "panda", "double_pendulum", "prismatic_arm"]
TOLERANCE = 1e-10


def fixture(name: str) -> dict:
    return json.loads((FIXTURES / f"{name}.json").read_text())


def load_fixture_robot(data: dict) -> robot.Robot:
    return robot.load(
        FIXTURES / data["urdf"], tip=data["tip_link"], locked=data["locked"], gravity=tuple(data["gravity"])
    )


def relative_errors(ours: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per sample: the largest entry difference over the largest entry of the reference."""
    axes = tuple(range(1, reference.ndim))
    return np.abs(ours - reference).max(axis=axes) / np.abs(reference).max(axis=axes)


@pytest.mark.parametrize("name", ROBOTS)
def test_dynamics_match_the_pinocchio_fixtures(name):
    data = fixture(name)
    arm = load_fixture_robot(data)
    assert arm.joint_names == data["joint_names"]
    assert arm.dof == len(data["joint_names"]) and arm.tip_link == data["tip_link"]
    assert not arm.elastic and arm.elasticity is None
    samples = data["samples"]
    q, dq, ddq, tau = (np.array([s[key] for s in samples]) for key in ("q", "dq", "ddq", "tau"))
    expected = {key: np.array([s[key] for s in samples]) for key in ("rnea", "crba", "aba", "gravity")}
    ours = {
        "rnea": arm.inverse_dynamics(q, dq, ddq),
        "crba": arm.mass_matrix(q),
        "aba": arm.forward_dynamics(q, dq, tau),
        "gravity": arm.gravity_torque(q),
    }
    for key, value in ours.items():
        assert value.shape == expected[key].shape, key
        assert relative_errors(value, expected[key]).max() <= TOLERANCE, key


def test_one_row_gives_one_row():
    arm = load_fixture_robot(fixture("double_pendulum"))
    q, dq, ddq = np.array([0.3, -0.2]), np.array([1.0, 0.5]), np.array([0.1, 0.2])
    tau = arm.inverse_dynamics(q, dq, ddq)
    assert tau.shape == (2,) and arm.mass_matrix(q).shape == (2, 2)
    np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau), ddq, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(arm.mass_matrix(q) @ ddq + arm.inverse_dynamics(q, dq, 0 * ddq), tau, rtol=1e-12)
    np.testing.assert_allclose(arm.gravity_torque(q), arm.inverse_dynamics(q, 0 * q, 0 * q), rtol=1e-14)
    assert "2 joints" in repr(arm)


def test_the_urdf_may_be_given_as_text_and_gravity_changes():
    text = (FIXTURES / "urdf" / "double_pendulum.urdf").read_text()
    arm = robot.load(text, gravity=(0.0, 0.0, 0.0))
    assert arm.file == "<URDF text>" and arm.gravity == (0.0, 0.0, 0.0)
    assert np.all(arm.gravity_torque(np.array([0.4, 0.1])) == 0.0)


def test_elasticity_is_resolved_per_joint():
    path = FIXTURES / "urdf" / "double_pendulum.urdf"
    table = (
        "[joint1]\nstiffness = 5.0\nrotor_inertia = 0.01\n"
        "[joint2]\nstiffness = 6.0\ngear_ratio = 10\nmotor_inertia = 2e-4\n"
    )
    arm = robot.load(path, elasticity=table)
    assert arm.elastic
    elasticity = arm.elasticity
    assert elasticity is not None
    assert elasticity["joint2"]["rotor_inertia"] == pytest.approx(0.02)
    assert elasticity["joint1"]["damping"] == 0.0 and elasticity["joint1"]["coulomb_velocity"] == 0.01
    mapping = {"joint1": {"stiffness": 5.0, "rotor_inertia": 0.01}, "joint2": {"stiffness": 6, "rotor_inertia": 0.02}}
    assert robot.load(path, elasticity=mapping).elasticity == elasticity


def test_elasticity_errors_name_the_joint(tmp_path):
    path = FIXTURES / "urdf" / "double_pendulum.urdf"
    table = tmp_path / "arm.toml"
    table.write_text("[joint1]\nstiffness = 5.0\nrotor_inertia = 0.01\n[elbow]\nstiffness = 1.0\n")
    with pytest.raises(fastarm.ParameterError, match=r"arm\.toml: table for 'elbow' not a movable joint"):
        robot.load(path, elasticity=table)
    with pytest.raises(fastarm.ParameterError, match=r"\[joint1\]: unknown key 'stifness'"):
        robot.load(path, elasticity={"joint1": {"stifness": 5.0}})
    with pytest.raises(fastarm.DataError, match="missing.toml"):
        robot.load(path, elasticity=tmp_path / "missing.toml")


def test_a_missing_file_and_a_bad_urdf_raise_with_the_file_and_line(tmp_path):
    missing = tmp_path / "missing.urdf"
    with pytest.raises(fastarm.DataError, match=r"missing\.urdf: cannot read URDF file"):
        robot.load(missing)
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        '<robot name="bad">\n  <link name="base"/>\n  <link name="arm"/>\n'
        '  <joint name="shoulder" type="revolute">\n    <parent link="base"/>\n  </joint>\n</robot>\n'
    )
    with pytest.raises(fastarm.ParameterError, match=r"bad\.urdf:4: <joint 'shoulder'>: joint without <child"):
        robot.load(bad)
    with pytest.raises(fastarm.ParameterError, match=r"bad\.urdf:1: malformed XML"):
        bad.write_text("<robot")
        robot.load(bad)


def test_shapes_are_checked():
    arm = load_fixture_robot(fixture("double_pendulum"))
    with pytest.raises(fastarm.InputError, match=r"q must have shape \(n, 2\), found \[1, 3\]"):
        arm.gravity_torque(np.zeros(3))
    with pytest.raises(fastarm.InputError, match="dq has 1 rows, q has 2"):
        arm.inverse_dynamics(np.zeros((2, 2)), np.zeros(2), np.zeros((2, 2)))
    with pytest.raises(fastarm.InputError, match="gravity must have 3 components"):
        robot.load(FIXTURES / "urdf" / "double_pendulum.urdf", gravity=(0.0, -9.81))


def test_live_pinocchio_agrees():
    pinocchio = pytest.importorskip("pinocchio")
    rng = np.random.default_rng(20261234)
    for name in ("ur5", "double_pendulum"):
        data = fixture(name)
        arm = load_fixture_robot(data)
        model = pinocchio.buildModelFromUrdf(str(FIXTURES / data["urdf"]))
        state = model.createData()
        for _ in range(20):
            q, dq, ddq = (rng.uniform(-2.0, 2.0, arm.dof) for _ in range(3))
            reference = pinocchio.rnea(model, state, q, dq, ddq)
            assert relative_errors(arm.inverse_dynamics(q, dq, ddq)[None], reference[None])[0] <= TOLERANCE
            mass = pinocchio.crba(model, state, q)
            mass = np.triu(mass) + np.triu(mass, 1).T
            assert relative_errors(arm.mass_matrix(q)[None], mass[None])[0] <= TOLERANCE
            tau = rng.uniform(-5.0, 5.0, arm.dof)
            accelerations = pinocchio.aba(model, state, q, dq, tau)
            assert relative_errors(arm.forward_dynamics(q, dq, tau)[None], accelerations[None])[0] <= TOLERANCE
