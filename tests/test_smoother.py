"""The Rauch–Tung–Striebel smoother on the paper's scenario: what it gains over the forward
filter, that it is never less certain, that its intervals hold, and the command line. (Its
equality with the closed-form smoother and the batch solution on a linear model is
crates/fastarm-core/tests/estimate_linear.rs.)"""

import numpy as np
import pytest

import fastarm
from fastarm import fivebar
from fastarm.cli import main
from fastarm.estimation import FILTERS
from fastarm.estimation import PAPER_MEASURED as FORMULATIONS
from fastarm.io.measurements import read_measurements

RUNS = 20
ACCELERATION = [fivebar.QUANTITIES.index(n) for n in ("ddq_l1", "ddq_l2")]
JERK = [fivebar.QUANTITIES.index(n) for n in ("dddq_l1", "dddq_l2")]
ANGLES_AND_VELOCITIES = [fivebar.QUANTITIES.index(n) for n in ("q_l1", "q_l2", "dq_l1", "dq_l2")]


@pytest.fixture(scope="module")
def simulations():
    return [fastarm.simulate(seed=seed) for seed in range(1, RUNS + 1)]


def rmse(result, simulation):
    window = simulation.t > 1.0
    return np.sqrt(np.mean((result.estimates[window] - simulation.truth[window]) ** 2, axis=0))


@pytest.mark.parametrize("name", FILTERS)
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_the_smoother_beats_the_filter(simulations, name, formulation):
    """Mean over 20 runs of the paper scenario with the paper's Q and R, the smoothed RMSE over
    the forward filter's. Consistent formulation: acceleration at most 0.6 (measured 0.53 and
    0.55 over 200 runs), jerk at most 0.97 (0.95 and 0.91: with the paper's generous Q the jerk
    gains little). Paper formulation, whose acceleration and jerk states follow a random walk
    the physics does not: every quantity better, angles and velocities by a quarter
    (docs/estimation.md, smoothing)."""
    ratios = []
    for simulation in simulations:
        run = {
            smooth: fastarm.estimate(
                "fivebar", name, formulation, t=simulation.t, z=simulation.measurements, smooth=smooth
            )
            for smooth in (False, True)
        }
        ratios.append(rmse(run[True], simulation) / rmse(run[False], simulation))
        assert run[True].diagnostics["repairs"] == run[False].diagnostics["repairs"] == 0
    mean = np.mean(ratios, axis=0)
    if formulation == "consistent":
        assert np.all(mean[ACCELERATION] <= 0.6), mean[ACCELERATION]
        assert np.all(mean[JERK] <= 0.97), mean[JERK]
    else:
        assert np.all(mean < 1.0), mean
        assert np.all(mean[ANGLES_AND_VELOCITIES] <= 0.8), mean[ANGLES_AND_VELOCITIES]


@pytest.mark.parametrize("name", FILTERS)
def test_smoothed_intervals_are_narrower_and_still_hold(simulations, name):
    """Every smoothed standard deviation is at most the filtered one, and the smoothed 95 %
    intervals of acceleration and jerk still contain the truth at 95 % of the rows after 1 s or
    more (with the paper's generous Q they are conservative, as the forward filter's are)."""
    simulation = simulations[0]
    forward, smoothed = (
        fastarm.estimate("fivebar", name, "consistent", t=simulation.t, z=simulation.measurements, smooth=smooth)
        for smooth in (False, True)
    )
    assert np.all(smoothed.std <= forward.std * (1 + 1e-9) + 1e-12)
    assert np.all(smoothed.state_std <= forward.state_std * (1 + 1e-9) + 1e-12)
    np.testing.assert_array_equal(smoothed.nis, forward.nis)
    np.testing.assert_array_equal(smoothed.estimates[-1], forward.estimates[-1])
    window = simulation.t > 1.0
    inside = []
    for simulation in simulations:
        result = fastarm.estimate("fivebar", name, "consistent", t=simulation.t, z=simulation.measurements, smooth=True)
        error = np.abs(result.estimates[window] - simulation.truth[window])
        inside.append(np.mean(error[:, ACCELERATION + JERK] <= 1.96 * result.std[window][:, ACCELERATION + JERK]))
    assert np.mean(inside) >= 0.95, np.mean(inside)


def test_missing_rows_are_smoothed_through(simulations):
    """Rows without measurements: the forward filter only predicts across them, the smoother
    bridges them from both ends. Across 4 rows its angle error is under half the forward one
    (measured 0.008 against 0.05 rad); across 0.3 s, where the paper's Q lets the forward
    standard deviation grow to 3 rad, the smoothed one stays below 0.5 rad and covers its error."""
    simulation = simulations[0]
    for end, better in ((4.06, True), (4.3, False)):
        z = simulation.measurements.copy()
        gap = (simulation.t > 4.0) & (simulation.t < end)
        z[gap] = np.nan
        forward, smoothed = (
            fastarm.estimate("fivebar", "ekf", "consistent", t=simulation.t, z=z, smooth=smooth)
            for smooth in (False, True)
        )
        assert forward.diagnostics["skipped_updates"] == gap.sum()
        forward_error, smoothed_error = (
            np.abs(r.estimates[gap] - simulation.truth[gap])[:, 0:2] for r in (forward, smoothed)
        )
        assert np.all(smoothed_error <= 3 * smoothed.std[gap][:, 0:2])
        assert np.all(smoothed.std[gap] <= forward.std[gap])
        if better:
            assert smoothed_error.max() < 0.5 * forward_error.max()
        else:
            assert smoothed.std[gap][:, 0:2].max() < 0.5 < forward.std[gap][:, 0:2].max()


def test_the_cli_writes_the_smoothed_estimates_under_the_same_columns(tmp_path, capsys):
    log, forward, smoothed = tmp_path / "run.csv", tmp_path / "forward.csv", tmp_path / "smoothed.csv"
    assert main(["simulate", "fivebar", "--duration", "3", "--output", str(log)]) == 0
    assert main(["estimate", str(log), "--filter", "ekf", "--output", str(forward)]) == 0
    assert main(["estimate", str(log), "--filter", "ekf", "--smooth", "--output", str(smoothed)]) == 0
    assert "ekf smoothed" in capsys.readouterr().out
    header = forward.read_text().splitlines()[0]
    assert smoothed.read_text().splitlines()[0] == header
    names = header.split(",")[1:]
    a, b = (read_measurements(path, names, (), optional_columns=()) for path in (forward, smoothed))
    jerk = names.index("dddq_l1_std")
    assert np.all(b.z[:-1, jerk] < a.z[:-1, jerk])
