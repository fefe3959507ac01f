"""A log estimated from file to file in batches (`fastarm.streaming.estimate_file`, what
`fastarm estimate` runs without --smooth): the same numbers as `fastarm.estimate` on the whole
log, bit for bit, whatever the batch size; errors at a batch boundary name the row."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import fastarm
from fastarm import fivebar
from fastarm.io.logs import read_log
from fastarm.io.measurements import iter_measurements, write_table
from fastarm.streaming import OUTPUT_COLUMNS, estimate_file


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    sim = fastarm.simulate(seed=4)
    path = tmp_path_factory.mktemp("stream") / "log.parquet"
    z = sim.measurements.copy()
    z[100:300, 0] = z[100, 0]  # a stuck encoder across batch boundaries
    columns = {"t": sim.t, **{name: z[:, i] for i, name in enumerate(fivebar.MEASUREMENT_COLUMNS)}}
    columns |= {"u1": sim.inputs[:, 0], "u2": sim.inputs[:, 1]}
    pq.write_table(pa.table(columns), path, row_group_size=128)
    return sim, z, path


@pytest.mark.parametrize(("batch_rows", "suffix"), [(1, ".csv"), (97, ".parquet"), (10**6, ".parquet")])
def test_batches_give_the_whole_logs_estimates_bit_for_bit(tmp_path, log, batch_rows, suffix):
    sim, z, path = log
    output = tmp_path / f"est{suffix}"
    summary = estimate_file(path, output, filter="ekf", batch_rows=batch_rows)
    whole = fastarm.estimate("fivebar", "ekf", "consistent", t=sim.t, z=z, u=sim.inputs)
    written = read_table(output)
    assert list(written) == list(OUTPUT_COLUMNS)
    for i, name in enumerate(fivebar.QUANTITIES):
        np.testing.assert_array_equal(written[name], whole.estimates[:, i])
        np.testing.assert_array_equal(written[f"{name}_std"], whole.std[:, i])
    np.testing.assert_array_equal(written["nis"], whole.nis)
    assert summary["rows"] == sim.t.size and summary["diagnostics"] == whole.diagnostics
    assert summary["stuck_episodes"] == whole.stuck_episodes(fivebar.MEASUREMENT_COLUMNS)
    assert len(summary["stuck_episodes"]) == 1


def read_table(path):
    if path.suffix == ".parquet":
        table = pq.read_table(path)
        return {name: table[name].to_numpy() for name in table.column_names}
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: data[name] for name in data.dtype.names}


def test_a_time_that_goes_back_at_a_batch_boundary_names_its_row(tmp_path):
    t = np.arange(10) * 0.014
    t[5] = t[3]
    columns = {"t": t, "q_l1": np.ones(10), "q_l2": np.ones(10), "dq_l1": np.zeros(10), "dq_l2": np.zeros(10)}
    path = tmp_path / "bad.parquet"
    pq.write_table(pa.table(columns), path)
    output = tmp_path / "est.csv"
    for batch_rows in (5, 3):
        with pytest.raises(fastarm.DataError, match=r"row index 5, column 't': time 0.042.* is not greater"):
            estimate_file(path, output, batch_rows=batch_rows)
        assert not output.exists()
    with pytest.raises(fastarm.DataError, match=r"row index 5, column 't'"):
        read_log(path)
    with pytest.raises(fastarm.InputError, match="batch_rows = 0"):
        estimate_file(path, output, batch_rows=0)


@pytest.mark.parametrize("batch_rows", [1, 97, 10**6])
def test_a_csv_log_streams_to_the_same_estimates(tmp_path, log, batch_rows):
    sim, z, _ = log
    source = tmp_path / "log.csv"
    write_table(source, ("t", *fivebar.MEASUREMENT_COLUMNS, "u1", "u2"), np.column_stack([sim.t, z, sim.inputs]))
    output = tmp_path / "est.parquet"
    estimate_file(source, output, filter="ekf", batch_rows=batch_rows)
    whole = fastarm.estimate("fivebar", "ekf", "consistent", t=sim.t, z=z, u=sim.inputs)
    np.testing.assert_array_equal(read_table(output)["dddq_l2"], whole.estimate("dddq_l2"))
    batches = list(iter_measurements(source, batch_rows))
    assert sum(b.t.size for b in batches) == sim.t.size and batches[0].t.size == min(batch_rows, sim.t.size)


def test_a_csv_time_that_goes_back_at_a_batch_boundary_names_its_line(tmp_path):
    source = tmp_path / "bad.csv"
    source.write_text("t,q_l1,q_l2\n0,1,1\n0.1,1,1\n0.2,1,1\n0.15,1,1\n0.3,1,1\n")
    for batch_rows in (3, 2, None):
        with pytest.raises(fastarm.DataError, match=r"bad.csv, line 5, column 't': time 0.15 is not greater than"):
            if batch_rows is None:
                read_log(source)
            else:
                list(iter_measurements(source, batch_rows))


@pytest.mark.parametrize(("filter", "batch_rows"), [("ekf", 1), ("ukf", 97), ("sr-ukf-additive", 250), ("ekf", 10**6)])
def test_the_smoother_in_segments_gives_the_whole_logs_smoothed_estimates_bit_for_bit(
    tmp_path, log, filter, batch_rows
):
    sim, z, path = log
    output = tmp_path / "smoothed.csv"
    summary = estimate_file(path, output, filter=filter, batch_rows=batch_rows, smooth=True)
    whole = fastarm.estimate("fivebar", filter, "consistent", t=sim.t, z=z, u=sim.inputs, smooth=True)
    forward = fastarm.estimate("fivebar", filter, "consistent", t=sim.t, z=z, u=sim.inputs)
    written = read_table(output)
    for i, name in enumerate(fivebar.QUANTITIES):
        np.testing.assert_array_equal(written[name], whole.estimates[:, i])
        np.testing.assert_array_equal(written[f"{name}_std"], whole.std[:, i])
    np.testing.assert_array_equal(written["nis"], whole.nis)
    assert not np.array_equal(written["ddq_l1"], forward.estimate("ddq_l1")), "the estimates are smoothed"
    assert summary["rows"] == sim.t.size and summary["diagnostics"] == whole.diagnostics
    assert [p.name for p in tmp_path.iterdir()] == ["smoothed.csv"], "the forward pass's files are removed"
