"""Sweeps (`fastarm sweep`): the TOML format, task expansion, the local and the Dask backend
(a real local cluster of 2 workers) giving identical results, resuming, the CLI and the report."""

import subprocess
import sys
from pathlib import Path

import pytest

from fastarm import InputError, sweep
from fastarm.control import closed_loop

FASTARM = Path(sys.executable).parent / "fastarm"
SMALL = Path(__file__).parent.parent / "examples" / "sweeps" / "small.toml"


def run(*args, cwd=None):
    return subprocess.run([str(FASTARM), *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=120)


def tiny(**changes) -> sweep.SweepSpec:
    document = {
        "controllers": ["pd", "dm"],
        "repetitions": 2,
        "cycles": 1,
        "axes": {"acceleration_g": [20, 40], "payload_kg": [0.0, 0.01]},
    }
    document.update(changes)
    return sweep.parse(document)


@pytest.mark.parametrize(
    "document, name",
    [
        ({"controlers": ["pd"]}, "controlers"),
        ({"axes": {"acceleration": [20]}}, "acceleration"),
        ({"axes": {"acceleration_g": []}}, "acceleration_g"),
        ({"axes": {"payload_kg": {"start": 0, "stop": 1}}}, "num"),
        ({"axes": {"payload_kg": {"start": 0, "stop": 1, "num": 2, "step": 1}}}, "step"),
        ({"axes": {"acceleration_g": [20, "x"]}}, "acceleration_g"),
        ({"axes": {"payload_kg": [-0.1]}}, "payload_kg"),
        ({"controllers": ["pd", "lqr"]}, "lqr"),
        ({"observers": ["kalman"]}, "kalman"),
        ({"metrics": ["peak_to_peak_deg", "jerk"]}, "jerk"),
        ({"repetitions": 0}, "repetitions"),
    ],
)
def test_invalid_sweeps_name_the_bad_key(document, name):
    with pytest.raises(InputError, match=name):
        sweep.parse(document)


def test_tasks_expand_the_grid_with_seeded_repetitions():
    spec = tiny(axes={"acceleration_g": [20, 40, 60], "payload_kg": {"start": 0, "stop": 0.02, "num": 3}}, seed=7)
    tasks = sweep.tasks(spec)
    assert len(tasks) == spec.task_count == 3 * 3 * 2 * 2
    assert len({t["task_id"] for t in tasks}) == len(tasks)
    assert {t["seed"] for t in tasks} == {7, 8}
    assert sweep.tasks(spec)[5]["task_id"] == tasks[5]["task_id"]


def test_a_sweep_beyond_its_task_limit_is_refused_before_any_work(tmp_path):
    spec = tiny(axes={"acceleration_g": [20, 40, 60]})
    with pytest.raises(InputError, match=f"{spec.task_count} tasks .* exceed the limit of {spec.task_count - 1}"):
        sweep.run(spec, tmp_path / "out", max_tasks=spec.task_count - 1)
    assert not (tmp_path / "out").exists()


def test_a_task_is_the_closed_loop_with_its_settings():
    task = next(t for t in sweep.tasks(tiny()) if t["acceleration_g"] == 40 and t["controller"] == "dm")
    row = sweep.run_task(task)
    direct = closed_loop("dm", cycles=1, max_acceleration=40 * sweep.G, position_noise=1e-5, seed=task["seed"]).metrics
    assert row["peak_to_peak_deg"] == direct["peak_to_peak_deg"]
    assert row["rms_error_deg"] == direct["rms_error_deg"] > 0


def test_infeasible_cycle_fails_before_any_run(tmp_path):
    spec = tiny(axes={"acceleration_g": [0.5]})
    with pytest.raises(InputError, match="0.5 G"):
        sweep.run(spec, tmp_path / "out")
    assert not list((tmp_path / "out").glob("*.parquet"))


def test_local_and_dask_backends_give_identical_results_and_resume(tmp_path):
    spec = tiny()
    local = sweep.run(spec, tmp_path / "local", backend="local", workers=2)
    dask = sweep.run(spec, tmp_path / "dask", backend="dask", workers=2)
    assert local.ran == dask.ran == spec.task_count == 16
    a, b = sweep.read_results(tmp_path / "local"), sweep.read_results(tmp_path / "dask")
    assert a.num_rows == 16 and a.equals(b)
    again = sweep.run(spec, tmp_path / "dask", backend="local")
    assert again.ran == 0 and again.skipped == 16
    rows = {(r["acceleration_g"], r["payload_kg"], r["controller"], r["repetition"]): r for r in a.to_pylist()}
    assert rows[(40.0, 0.01, "dm", 0)]["rms_error_deg"] != rows[(40.0, 0.01, "dm", 1)]["rms_error_deg"]


def test_cli_sweep_and_report(tmp_path):
    result = run("sweep", "--help")
    assert result.returncode == 0 and "--backend" in result.stdout
    result = run("sweep", SMALL, "--output", tmp_path / "small", "--workers", "2")
    assert result.returncode == 0, result.stderr
    assert "16 tasks, ran 16" in result.stdout
    result = run("sweep", SMALL, "--output", tmp_path / "small")
    assert result.returncode == 0 and "ran 0, skipped 16" in result.stdout
    from fastarm.sweep_report import write

    section = write(tmp_path / "small", tmp_path / "figures", prefix="sweep/")
    assert "DM's improvement over PD" in section and "| 40 | 20 |" in section
    assert (tmp_path / "figures" / "sweep_improvement.png").stat().st_size > 0
    assert (tmp_path / "figures" / "sweep_admissibility.png").stat().st_size > 0


def test_cli_bad_sweep_file_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('controllers = ["pd"]\nbogus = 1\n')
    result = run("sweep", bad, "--output", tmp_path / "out")
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and "bogus" in result.stderr
    result = run("sweep", tmp_path / "missing.toml")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    result = run("reproduce", "all", "--sweep", tmp_path / "nothing", "--output-dir", tmp_path / "r")
    assert result.returncode == 2 and "sweep.json" in result.stderr
