"""Identification from logs, as a user runs it: the excitation file, the closed-loop log, then
``fastarm identify`` with every output; the identified parameters fed back to ``--params``; an
estimation with them; bad logs."""

from __future__ import annotations

import json

import numpy as np
import pytest

import fastarm
from fastarm import fivebar, fivebar_control, identification
from fastarm.cli import main

# A robot whose every joint parameter differs from the paper's.
OTHER = {"K1": 130.0, "K2": 170.0, "J1": 0.8, "J2": 1.8, "B1": 0.2, "B2": 0.12, "I1": 1.3, "I4": 2.4}


def truth(params=None) -> np.ndarray:
    p = fivebar.parameters(params)
    c = fivebar.constants(p)
    return np.array([[c[f"d{i}{i}"], c[f"c{i}"], p[f"K{i}"], p[f"J{i}"], p[f"B{i}"]] for i in (1, 2)])


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """An excitation file and two logs of the motor PD tracking it on the robot OTHER: 16-bit
    link and motor encoders, no velocity sensor, 1 % torque noise, seeds 1 and 2."""
    folder = tmp_path_factory.mktemp("identification")
    robot = folder / "robot.toml"
    robot.write_text("".join(f"{k} = {v}\n" for k, v in OTHER.items()))
    reference = folder / "ref.csv"
    assert main(["trajectory", "fivebar", "--excitation", "--params", str(robot), "--output", str(reference)]) == 0
    paths = []
    for seed in (1, 2):
        log = folder / f"log{seed}.csv"
        argv = ["control", "fivebar", "--controller", "motor-pd", "--states", "true", "--trajectory", str(reference)]
        argv += ["--encoder-bits", "16", "--motor-encoders", "--torque-noise", "0.01", "--velocity-noise", "none"]
        assert main([*argv, "--seed", str(seed), "--params", str(robot), "--output", str(log)]) == 0
        paths.append(log)
    return folder, robot, paths


def test_the_cli_identifies_the_robot_and_writes_every_output(logs, capsys):
    folder, robot, (log, other) = logs
    outputs = {name: folder / name for name in ("id.json", "id.toml", "id.png")}
    argv = ["identify", "fivebar", str(log), "--json", str(outputs["id.json"]), "--output", str(outputs["id.toml"])]
    assert main([*argv, "--plot", str(outputs["id.png"]), "--validate", str(other)]) == 0
    printed = capsys.readouterr().out
    assert "joint1: d = " in printed and "validation on" in printed
    report = json.loads(outputs["id.json"].read_text())
    expected = truth(robot)
    limits = (0.005, 0.05, 0.005, 0.005, 0.03)
    for i in range(2):
        for p, name in enumerate(identification.PARAMETERS):
            entry = report["parameters"][f"joint{i + 1}"][name]
            assert abs(entry["value"] / expected[i, p] - 1) < limits[p], (i, name, entry)
            assert entry["rel_std_pct"] == pytest.approx(100 * entry["std"] / abs(entry["value"]))
    assert report["method"] == "wls" and report["filter"]["cutoff_hz"] > 0
    assert set(report["residual_rms"]["joint1"]) == {"link", "motor"}
    assert report["condition_number"]["joint2"] > 1
    # The second log is of the same robot: the identified model predicts its torques far better
    # than the paper's parameters do.
    validation = report["validation"]
    for identified, default in zip(validation["identified"], validation["default"], strict=True):
        assert identified < 0.01 < default
    assert outputs["id.png"].stat().st_size > 10_000
    # The parameter file is accepted by --params, and it says what it stands for.
    assert main(["params", "fivebar", "--params", str(outputs["id.toml"])]) == 0
    resolved = fivebar.parameters(outputs["id.toml"])
    assert resolved["d11"] == pytest.approx(expected[0, 0], rel=0.005)


def test_identified_parameters_bring_the_estimation_to_the_true_parameters(logs):
    """Estimation on a log of the robot OTHER: with the identified parameters the UKF's
    acceleration and jerk RMSE is within 10 % of that with the true parameters; with the paper's
    it is far worse."""
    _folder, robot, (log, _other) = logs
    identified = identification.identify("fivebar", log).params()
    simulation = fivebar.simulate(duration=3.0, params=robot)

    def rmse(params) -> float:
        result = fastarm.estimate("fivebar", "ukf", t=simulation.t, z=simulation.measurements, params=params)
        errors = [result.estimate(n) - simulation.true(n) for n in ("ddq_l1", "ddq_l2", "dddq_l1", "dddq_l2")]
        scales = [np.sqrt(np.mean(simulation.true(n) ** 2)) for n in ("ddq_l1", "ddq_l2", "dddq_l1", "dddq_l2")]
        return float(np.mean([np.sqrt(np.mean(e**2)) / s for e, s in zip(errors, scales, strict=True)]))

    true, found, paper = rmse(robot), rmse(identified), rmse(None)
    assert found < 1.1 * true, (found, true)
    assert paper > 1.5 * true, (paper, true)


def test_every_method_and_the_arrays_api(logs):
    _folder, robot, (log, _other) = logs
    arrays = identification.read_fivebar_log(log)
    expected = truth(robot)
    for method in identification.METHODS:
        result = identification.identify("fivebar", arrays, method=method)
        assert result.method == method
        std = np.array(
            [[result.parameters[f"joint{i + 1}"][p]["std"] for p in identification.PARAMETERS] for i in (0, 1)]
        )
        if method != "output-error":  # Its intervals are too narrow: docs/identification.md, output error.
            assert np.all(np.abs(result.values() - expected) < 4 * std), method
        if method != "iv":  # IV's instruments are weaker: intervals of up to 10 % on B.
            assert np.all(np.abs(result.values()[:, [0, 2, 3]] / expected[:, [0, 2, 3]] - 1) < 0.005)
    fixed = identification.identify("fivebar", arrays, cutoff=20.0)
    assert fixed.filter["cutoff_hz"] == 20.0


def test_bad_logs_are_one_line_errors(logs, tmp_path, capsys):
    _folder, _robot, (log, _other) = logs
    header, *rows = log.read_text().splitlines()
    names = header.split(",")
    keep = [i for i, n in enumerate(names) if n not in ("q_m1", "q_m2")]
    no_motor = tmp_path / "no_motor.csv"
    no_motor.write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in [header, *rows[:3000]]) + "\n")
    assert main(["identify", "fivebar", str(no_motor), "--sensors", "two-encoder"]) == 2
    assert "no motor encoder columns q_m1, q_m2" in capsys.readouterr().err
    with pytest.raises(fastarm.InputError, match="unknown identification method"):
        identification.identify("fivebar", log, method="magic")
    uneven = tmp_path / "uneven.csv"
    lines = [header, *rows[:3000]]
    cells = lines[50].split(",")
    cells[0] = repr(float(cells[0]) + 3e-4)
    lines[50] = ",".join(cells)
    uneven.write_text("\n".join(lines) + "\n")
    assert main(["identify", "fivebar", str(uneven)]) == 2
    assert "not uniformly spaced" in capsys.readouterr().err


def test_without_motor_encoders_the_link_only_form_identifies_the_robot(logs, tmp_path, capsys):
    """The paper's sensor set: link encoders and torques. d, K and J within 5 % of the robot
    OTHER, inside their intervals; the torque predicted from the link angles alone."""
    _folder, robot, (log, other) = logs
    header, *rows = log.read_text().splitlines()
    keep = [i for i, n in enumerate(header.split(",")) if n not in ("q_m1", "q_m2")]
    link_only = tmp_path / "link_only.csv"
    link_only.write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in [header, *rows]) + "\n")
    output = tmp_path / "id.json"
    assert main(["identify", "fivebar", str(link_only), "--json", str(output), "--validate", str(link_only)]) == 0
    assert "link-only" in capsys.readouterr().out
    report = json.loads(output.read_text())
    assert report["sensors"] == "link-only" and report["filter"]["order"] == 8
    expected = truth(robot)
    for i in range(2):
        for p, name in enumerate(identification.PARAMETERS):
            entry = report["parameters"][f"joint{i + 1}"][name]
            assert abs(entry["value"] - expected[i, p]) < 4 * entry["std"], (i, name, entry)
            if name in ("d", "K", "J"):
                assert abs(entry["value"] / expected[i, p] - 1) < 0.05, (i, name, entry)
    assert max(report["validation"]["identified"]) < 0.02
    # Output error needs the motor encoders.
    assert main(["identify", "fivebar", str(link_only), "--method", "output-error"]) == 2
    assert "needs the motor encoders" in capsys.readouterr().err


def test_the_excitation_respects_its_limits_and_reaches_past_the_resonance():
    excitation = fivebar_control.excitation(position_limit=0.3, velocity_limit=2.0, torque_limit=30.0)
    peaks = excitation.peaks
    for i in range(2):
        ratios = (peaks["position"][i] / 0.3, peaks["velocity"][i] / 2.0, peaks["torque"][i] / 30.0)
        assert max(ratios) == pytest.approx(1.0, abs=2e-3)
    assert excitation.max_frequency == pytest.approx(2.5 * max(excitation.resonances))
    assert np.allclose(excitation.q_d[[0, -1]], fivebar_control.EXCITATION_DEFAULTS["centre"])
    with pytest.raises(fastarm.InputError, match="unknown excitation setting"):
        fivebar_control.excitation(amplitude=1.0)
    with pytest.raises(fastarm.FastarmError, match="torque limit"):
        fivebar_control.excitation(torque_limit=0.1)


def test_par2_from_three_pd_cycles_as_a_user_runs_it(tmp_path, capsys):
    """fastarm simulate par2 writes a log; fastarm identify par2 finds every combination within
    3 % of the plant's (a heavier platform here), and its parameter file, with M2 as given,
    rebuilds a plant of the same combinations."""
    log, report, params_file = tmp_path / "par2.csv", tmp_path / "par2.json", tmp_path / "par2.toml"
    plant = ["--set", "M_p=0.03", "--set", "f_d=0.5"]
    assert main(["simulate", "par2", "--controller", "pd", "--cycles", "3", *plant, "--output", str(log)]) == 0
    assert main(["identify", "par2", str(log), *plant, "--json", str(report), "--output", str(params_file)]) == 0
    assert "as parameters (M2 as given)" in capsys.readouterr().out
    truth = identification.par2_combinations({"M_p": 0.03, "f_d": 0.5})
    found = json.loads(report.read_text())["parameters"]
    for name in identification.PAR2_COMBINATIONS:
        assert abs(found[name]["value"] / truth[name] - 1) < 0.03, (name, found[name], truth[name])
        assert found[name]["std"] > 0
    rebuilt = identification.par2_combinations(params_file)
    for name in identification.PAR2_COMBINATIONS:
        assert rebuilt[name] == pytest.approx(found[name]["value"], rel=1e-9)
    # Validated on a log of the dual-mode controller on the same plant: the identified model
    # predicts its torques, the default plant's combinations (a lighter platform) do not.
    other, figure, checked = tmp_path / "dm.csv", tmp_path / "par2.png", tmp_path / "checked.json"
    assert main(["simulate", "par2", "--controller", "dm", "--cycles", "2", *plant, "--output", str(other)]) == 0
    argv = ["identify", "par2", str(log), "--validate", str(other), "--plot", str(figure), "--json", str(checked)]
    assert main(argv) == 0
    validation = json.loads(checked.read_text())["validation"]
    assert max(validation["identified"]) < 0.02 and min(validation["default"]) > 5 * max(validation["identified"])
    assert figure.stat().st_size > 10_000
    for option in (["--method", "output-error"], ["--sensors", "link-only"]):
        assert main(["identify", "par2", str(log), *option]) == 2
        assert "five-bar only" in capsys.readouterr().err


def test_estimate_uses_motor_encoder_columns_when_the_log_has_them(tmp_path, capsys):
    """A log with motor encoders runs the ``encoders`` formulation by default: the motor angle
    measures the spring's deflection, so the link acceleration's error falls several fold."""
    log = tmp_path / "encoders.csv"
    argv = ["control", "fivebar", "--controller", "feedback-linearization", "--states", "true", "--duration", "4"]
    assert main([*argv, "--motor-encoders", "--output", str(log)]) == 0
    errors = {}
    for formulation in (None, "consistent"):
        out = tmp_path / f"{formulation}.csv"
        chosen = [] if formulation is None else ["--formulation", formulation]
        assert main(["estimate", str(log), *chosen, "--output", str(out)]) == 0
        printed = capsys.readouterr().out
        assert ("encoders formulation" in printed) == (formulation is None)
        estimates = np.genfromtxt(out, delimiter=",", names=True)
        truth = np.genfromtxt(log, delimiter=",", names=True)
        after = truth["t"] > 2
        errors[formulation] = np.sqrt(np.mean((estimates["ddq_l1"] - truth["true_ddq_l1"])[after] ** 2))
    assert errors[None] < errors["consistent"] / 3, errors
    with pytest.raises(fastarm.InputError, match="shape"):
        fastarm.estimate("fivebar", "ukf", "encoders", t=[0.0, 0.1], z=np.zeros((2, 4)))
    no_motor = tmp_path / "no_motor.csv"
    no_motor.write_text("t,q_l1,q_l2,dq_l1,dq_l2\n0,1.5,3.1,0,0\n0.014,1.5,3.1,0,0\n")
    assert main(["estimate", str(no_motor), "--formulation", "encoders", "--output", str(tmp_path / "x.csv")]) == 2
    assert "needs the motor encoder columns" in capsys.readouterr().err
