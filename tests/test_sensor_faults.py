"""Sensor faults on the paper's scenario: outliers (innovation gate), dropped rows and uneven
time steps, missing cells, a stuck encoder."""

import numpy as np
import pytest

import fastarm
from fastarm.estimation import FILTERS
from fastarm.estimation import PAPER_MEASURED as FORMULATIONS
from fastarm.fivebar import PAPER

SIGMA = np.sqrt(PAPER["measurement_noise_diagonal"])


@pytest.fixture(scope="module")
def scenario():
    return fastarm.simulate(seed=1)


def rmse(result, simulation, rows=slice(None)):
    window = simulation.t[rows] > 1.0
    return np.sqrt(np.mean((result.estimates[window] - simulation.truth[rows][window]) ** 2, axis=0))


def with_outliers(z, fraction=0.05, size=20.0, seed=7):
    rng = np.random.default_rng(seed)
    hit = rng.random(z.shape) < fraction
    corrupted = z.copy()
    corrupted[hit] += size * SIGMA[np.nonzero(hit)[1]] * rng.choice([-1.0, 1.0], hit.sum())
    return corrupted, int(hit.sum())


@pytest.mark.parametrize("name", FILTERS)
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_gate_keeps_rmse_near_the_clean_run_and_ungated_does_not(scenario, name, formulation):
    # Measured: gated/clean at most 1.21x on any quantity; ungated up to 5.9x.
    z, injected = with_outliers(scenario.measurements)

    def run(measurements, gate):
        return fastarm.estimate("fivebar", name, formulation, t=scenario.t, z=measurements, gate=gate)

    clean = rmse(run(scenario.measurements, None), scenario)
    gated_result = run(z, 25.0)
    gated = rmse(gated_result, scenario)
    ungated = rmse(run(z, None), scenario)
    assert np.all(gated <= 1.5 * clean), gated / clean
    assert np.max(ungated / clean) > 1.5, ungated / clean
    assert gated_result.diagnostics["rejected_components"] == injected
    assert run(scenario.measurements, 25.0).diagnostics["rejected_components"] == 0


def test_dropped_rows_are_handled_by_the_per_row_time_step(scenario):
    # 20 % of the rows dropped: steps of 14, 28, 42 ms. The measured quantities stay within
    # 1.04x; the others degrade up to 1.8x (motor velocity) and 1.6x (jerk), partly because Q
    # is per step, as in the paper, and is not rescaled for longer steps (docs/decisions.md).
    keep = np.random.default_rng(3).random(len(scenario.t)) > 0.2
    keep[0] = True
    full = fastarm.estimate("fivebar", "ekf", "consistent", t=scenario.t, z=scenario.measurements)
    sparse = fastarm.estimate("fivebar", "ekf", "consistent", t=scenario.t[keep], z=scenario.measurements[keep])
    assert len(np.unique(np.round(np.diff(scenario.t[keep]), 6))) > 1
    ratio = rmse(sparse, scenario, keep) / rmse(full, scenario)
    assert np.all(ratio[[0, 1, 4, 5]] <= 1.1) and np.all(ratio <= 2.0), ratio


def test_missing_cells_degrade_gracefully(scenario):
    z = scenario.measurements.copy()
    z[np.random.default_rng(4).random(z.shape) < 0.3] = np.nan
    result = fastarm.estimate("fivebar", "ukf", "consistent", t=scenario.t, z=z)
    clean = fastarm.estimate("fivebar", "ukf", "consistent", t=scenario.t, z=scenario.measurements)
    assert np.all(np.isfinite(result.estimates))
    assert np.all(rmse(result, scenario) <= 1.6 * rmse(clean, scenario))


def test_after_a_stuck_encoder_the_gate_reopens_and_the_filter_reacquires(scenario):
    # Without stuck detection a stuck encoder drifts away slowly, so the gate cannot tell it from
    # a slow motion: the estimate follows it (6.3 rad off after 2 s). When the encoder works
    # again every good reading looks like an outlier; a hard gate would lock out for good. It
    # re-opens after 10 rejections in a row (measured: re-acquired 0.2 s after the fault).
    z = scenario.measurements.copy()
    stuck = (scenario.t > 4.0) & (scenario.t < 6.0)
    z[stuck, 0] = z[np.argmax(stuck), 0]
    after = scenario.t > 6.5
    gated = fastarm.estimate("fivebar", "ekf", "consistent", t=scenario.t, z=z, gate=25.0, stuck_after=None)
    assert gated.diagnostics["rejected_components"] >= 10 and gated.diagnostics["gate_reopenings"] >= 1
    error = np.abs(gated.estimate("q_l1")[after] - scenario.true("q_l1")[after])
    assert np.max(error) < 0.3, "the filter re-acquires once the encoder works again"
    # With the detection (the default) the stuck channel is not fused at all: the gate has
    # nothing to reject and the estimate never leaves the robot (tests/test_stuck_sensor.py).
    detected = fastarm.estimate("fivebar", "ekf", "consistent", t=scenario.t, z=z, gate=25.0)
    assert detected.diagnostics["stuck_episodes"] == 1 and detected.diagnostics["gate_reopenings"] == 0
    during = (scenario.t > 4.0) & (scenario.t < 6.5)
    assert np.max(np.abs(detected.estimate("q_l1")[during] - scenario.true("q_l1")[during])) < 1.0


def test_a_bad_gate_is_an_input_error(scenario):
    for gate in (0.0, -1.0, float("nan")):
        with pytest.raises(fastarm.InputError, match="innovation gate"):
            fastarm.estimate("fivebar", "ekf", "paper", t=scenario.t, z=scenario.measurements, gate=gate)
