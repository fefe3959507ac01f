"""fastarm's EKF on the elastic Panda against FilterPy's EKF driving the same model through
Pinocchio (fastarm.bench_arm, the side-by-side of `fastarm bench --arm`): the same discrete map
and Jacobian, built on Pinocchio's ABA and its analytic derivatives, give the same estimates.
Skipped where pin or filterpy is not installed (they come with the bench extra)."""

import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("filterpy")

from fastarm import bench, bench_arm  # noqa: E402


def test_filterpy_through_pinocchio_gives_fastarms_estimates():
    problem = bench_arm.arm_problem(duration=0.2, seed=3)
    fastarm, settings = bench_arm._fastarm(problem)
    peer = bench_arm._filterpy(problem, settings)()
    deviation = bench.relative_deviation(peer, fastarm())
    # Rounding, not a model difference: the first rows after the first-measurement start, with
    # P0's large velocity variances, amplify the two implementations' rounding (measured: 1.05e-9
    # of a link velocity's range at row 2, 1e-12 over 2000 rows of fastarm bench --arm).
    assert deviation < 1e-8, f"FilterPy + Pinocchio deviates from fastarm by {deviation:.1e}"
