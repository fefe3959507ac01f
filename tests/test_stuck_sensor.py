"""Stuck sensors: a reading frozen on a moving joint is found within the detection time and not
fused until it moves again; quantized encoders on a joint that comes to rest raise no alarm."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fastarm
from fastarm import fivebar, fivebar_control
from fastarm.io.measurements import write_table

FASTARM = Path(sys.executable).parent / "fastarm"
ENCODER_CHANNELS = ("q_l1", "q_l2", "q_m1", "q_m2", "dq_l1", "dq_l2")


def _frozen(seed=3, start=4.0, end=6.0, channel=0):
    sim = fastarm.simulate(seed=seed)
    z = sim.measurements.copy()
    a, b = np.searchsorted(sim.t, [start, end])
    z[a:b, channel] = z[a, channel]
    return sim, z


@pytest.mark.parametrize("filter", ["ekf", "ukf"])
def test_a_frozen_link_encoder_is_found_while_stuck_and_not_fused(filter):
    sim, z = _frozen()
    detected = fastarm.estimate("fivebar", filter, "consistent", t=sim.t, z=z)
    blind = fastarm.estimate("fivebar", filter, "consistent", t=sim.t, z=z, stuck_after=None)
    [(channel, start, end)] = detected.stuck_episodes(fivebar.MEASUREMENT_COLUMNS)
    assert channel == "q_l1" and detected.diagnostics["stuck_episodes"] == 1
    # Found after the detection time, once the filter's motion exceeds the threshold (here about
    # 0.2 s more, 17 rows at 14 ms), released at the first new reading.
    assert 4.0 + fastarm.estimation.STUCK_AFTER <= start <= 4.0 + fastarm.estimation.STUCK_AFTER + 0.3
    assert 6.0 <= end <= 6.0 + 0.015
    during = (sim.t >= 4.0) & (sim.t < 6.5)

    def rmse(result, name):
        i = fivebar.QUANTITIES.index(name)
        return np.sqrt(np.mean((result.estimates[during, i] - sim.true(name)[during]) ** 2))

    assert rmse(detected, "q_l1") < 0.2 * rmse(blind, "q_l1")
    assert rmse(detected, "ddq_l1") < 0.3 * rmse(blind, "ddq_l1")
    # Away from the episode nothing changes.
    before = sim.t < 4.0
    np.testing.assert_array_equal(detected.estimates[before], blind.estimates[before])


@pytest.mark.parametrize(("bits", "seed"), [(10, 1), (12, 1), (16, 1), (16, 2), (16, 5), (16, 8)])
def test_quantized_encoders_of_a_joint_coming_to_rest_raise_no_alarm(bits, seed):
    # 1 rad in 1 s, then 2 s at rest: the readings repeat for seconds, the joint does not move. The
    # 16-bit seeds 2, 5 and 8 raised false alarms at the start with the earlier threshold of 5.
    run = fivebar_control.run(
        "motor-pd", "true", trajectory="move", duration=3.0, encoder_bits=bits, motor_encoders=True, seed=seed
    )
    resolution = 2 * np.pi / 2**bits
    rest = run.t > 1.5
    assert min(len(np.unique(run.measurement[rest, k])) for k in range(4)) < rest.sum() / 2, "readings repeat"
    r = np.diag([resolution**2 / 12] * 4 + [0.7**2] * 2)
    for filter in ("ekf", "ukf-additive"):
        result = fastarm.estimate("fivebar", filter, "encoders", t=run.t, z=run.measurement, u=run.torque, R=r)
        assert result.diagnostics["stuck_episodes"] == 0, result.stuck_episodes(ENCODER_CHANNELS)
        assert not result.stuck.any()


def test_the_cli_reports_each_episode_and_can_turn_detection_off(tmp_path):
    sim, z = _frozen()
    log = tmp_path / "log.csv"
    write_table(log, ("t", *fivebar.MEASUREMENT_COLUMNS), np.column_stack([sim.t, z]))
    out = tmp_path / "est.csv"
    result = subprocess.run([str(FASTARM), "estimate", str(log), "-o", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "q_l1 stuck from t = 4.3" in result.stdout and "to t = 6.0" in result.stdout
    off = subprocess.run(
        [str(FASTARM), "estimate", str(log), "-o", str(out), "--stuck-after", "0"], capture_output=True, text=True
    )
    assert off.returncode == 0 and "stuck" not in off.stdout
    bad = subprocess.run(
        [str(FASTARM), "estimate", str(log), "-o", str(tmp_path / "x.csv"), "--stuck-after=-1"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--stuck-after = -1.0: must be a time in s" in bad.stderr
    assert not (tmp_path / "x.csv").exists()
