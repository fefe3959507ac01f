#!/usr/bin/env python3
"""Long logs in constant memory: time and peak memory of `fastarm estimate` (streaming) on a
Parquet log of ROWS rows, against `fastarm.estimate` on a 100,000-row slice already in memory
(scaled to ROWS), in one sitting; then the same for `--smooth` on SMOOTH_ROWS rows (its forward
pass goes to temporary files of about 1.5 kB per row). Writes a JSON file for
tools/docs_tables.py.

    .venv/bin/python tools/stream_benchmark.py [--rows 5000000] [--smooth-rows 1000000]
        [--json docs/results/stream_benchmark.json]

The log repeats the paper scenario's 715 measurement rows at 1 kHz stamps (the filter sees a
jump every 715 rows; the work per row is the same). Peak memory is the command's maximum
resident set size (getrusage of the child process, which includes what the benchmark itself held
when it started the command: the command runs first).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

import fastarm

COLUMNS = ("t", "q_l1", "q_l2", "dq_l1", "dq_l2", "u1", "u2")
SLICE = 100_000
FILTER = "ekf"


def write_log(path: Path, rows: int) -> None:
    sim = fastarm.simulate(seed=1)
    with pq.ParquetWriter(path, pa.schema([(c, pa.float64()) for c in COLUMNS])) as writer:
        for start in range(0, rows, sim.t.size):
            k = min(sim.t.size, rows - start)
            values = [np.arange(start, start + k) * 1e-3, *sim.measurements[:k].T, *sim.inputs[:k].T]
            writer.write_table(pa.table(values, names=list(COLUMNS)), row_group_size=65536)


def in_memory_seconds(path: Path, smooth: bool) -> float:
    table = pa.Table.from_batches([next(pq.ParquetFile(path).iter_batches(batch_size=SLICE))])
    t = table["t"].to_numpy()
    z = np.column_stack([table[c].to_numpy() for c in COLUMNS[1:5]])
    u = np.column_stack([table[c].to_numpy() for c in COLUMNS[5:]])
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        fastarm.estimate("fivebar", FILTER, "consistent", t=t, z=z, u=u, smooth=smooth)
        runs.append(time.perf_counter() - start)
    return statistics.median(runs)


def command(path: Path, output: Path, smooth: bool) -> tuple[float, float]:
    """Wall time and peak resident memory (MB) of one `fastarm estimate` run."""
    fastarm_cli = Path(sys.executable).parent / "fastarm"
    arguments = [str(fastarm_cli), "estimate", str(path), "-o", str(output), "--filter", FILTER]
    start = time.perf_counter()
    child = subprocess.Popen([*arguments, *(["--smooth"] if smooth else [])])
    _, status, usage = os.wait4(child.pid, 0)
    elapsed = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"fastarm estimate failed with exit code {os.waitstatus_to_exitcode(status)}")
    return elapsed, usage.ru_maxrss / 1024


def measure(folder: Path, rows: int, smooth: bool) -> dict:
    log, output = folder / f"log_{rows}.parquet", folder / "est.parquet"
    write_log(log, rows)
    # The command first: a child's peak memory counts the parent's pages it was forked with.
    elapsed, peak_mb = command(log, output, smooth)
    memory_slice = in_memory_seconds(log, smooth)
    log.unlink()
    return {
        "rows": rows,
        "filter": FILTER,
        "smooth": smooth,
        "in_memory_slice_rows": SLICE,
        "in_memory_slice_s": memory_slice,
        "in_memory_scaled_s": memory_slice * rows / SLICE,
        "command_s": elapsed,
        "ratio": elapsed / (memory_slice * rows / SLICE),
        "peak_memory_mb": peak_mb,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=5_000_000)
    parser.add_argument("--smooth-rows", type=int, default=1_000_000)
    parser.add_argument("--json", type=Path, default=Path("results/stream_benchmark.json"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        runs = [measure(Path(folder), args.rows, False), measure(Path(folder), args.smooth_rows, True)]
    result = {"runs": runs, "machine": f"{platform.machine()}, {platform.system()}, Python {platform.python_version()}"}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
