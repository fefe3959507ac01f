"""The side-by-side benchmark on a few steps: its JSON shape, a missing peer skipped with its
reason, the peers' model against fastarm's, and the command line. The peers' agreement with
fastarm is checked on recorded runs, without the peers: tests/test_peer_filterpy.py and
tests/test_peer_dynamax.py."""

import json
from importlib import metadata

import numpy as np
import pytest

from fastarm import bench, cli

STEPS = 20


def _check_fastarm_part(result, filters=bench.FILTERS):
    assert result["problem"]["steps"] == STEPS and result["problem"]["formulation"] == "paper"
    for name in filters:
        entry = result["results"]["fastarm"][name]
        assert entry["us_per_step"] > 0 and len(entry["repeats_us_per_step"]) == 1


def test_without_peers_times_fastarm_only():
    result = bench.run(repeats=1, steps=STEPS, peers=())
    _check_fastarm_part(result, bench.ALL_FILTERS)
    assert set(bench.ALL_FILTERS) >= {"ekf", "ukf", "ukf-additive", "iekf", "sr-ukf", "sr-ukf-additive"}
    assert result["ratios"] == {} and result["skipped"] == {}
    assert result["machine"]["cores"] >= 1 and result["machine"]["cpu"]
    json.dumps(result)


def test_a_missing_peer_is_skipped_with_its_reason(monkeypatch):
    real = metadata.version

    def version(package):
        if package == "filterpy":
            raise metadata.PackageNotFoundError(package)
        return real(package)

    monkeypatch.setattr(bench.metadata, "version", version)
    result = bench.run(repeats=1, steps=STEPS, peers=("filterpy",))
    _check_fastarm_part(result)
    assert "filterpy" not in result["results"] and "'filterpy' is not installed" in result["skipped"]["filterpy"]


def test_peer_model_is_fastarms_model():
    problem = bench.paper_problem(STEPS)
    model = bench._PaperModel(problem.parameters)
    import fastarm

    fast = bench._FastPaperModel(problem.parameters)
    x, u = problem.x0 + np.linspace(0.1, 1.2, 12), problem.u[0]
    np.testing.assert_allclose(model.rhs(x, u), fastarm.fivebar.dynamics("paper", x, u), rtol=1e-14)
    np.testing.assert_array_equal(fast.rhs(x, u), model.rhs(x, u))
    # FilterPy's Jacobian (hand-derived, chained through RK4) against complex-step differentiation.
    np.testing.assert_allclose(
        fast.rk4_jacobian(x, u, 0.014), model.rk4_jacobian_complex_step(x, u, 0.014), rtol=1e-12, atol=1e-12
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"repeats": 0}, "repeats"),
        ({"steps": 715}, "steps"),
        ({"peers": ("pykalman",)}, "unknown peer"),
        # fastarm's augmented UKF ("ukf") has no counterpart in the peers: not a bench filter.
        ({"filters": ("kalman",)}, "unknown filter"),
    ],
)
def test_bad_arguments_are_input_errors(kwargs, match):
    with pytest.raises(bench.InputError, match=match):
        bench.run(**kwargs)


def test_cli_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["bench", "--help"])
    assert exit_info.value.code == 0
    assert "usage: fastarm bench" in capsys.readouterr().out


def test_cli_writes_the_json(capsys, tmp_path):
    target = tmp_path / "bench.json"
    code = cli.main(["bench", "--json", str(target), "--repeats", "1", "--steps", str(STEPS), "--peers", "none"])
    assert code == 0, capsys.readouterr().err
    assert set(json.loads(target.read_text())["results"]["fastarm"]) == set(bench.ALL_FILTERS)
    assert list(tmp_path.iterdir()) == [target]


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--repeats", "x"], "expected an integer"),
        (["--steps", "0"], "steps = 0"),
        (["--peers", "kalman"], "unknown peer"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_code_2(capsys, tmp_path, args, match):
    code = cli.main(["bench", "--json", str(tmp_path / "b.json"), *args])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and match in err
    assert not (tmp_path / "b.json").exists()
