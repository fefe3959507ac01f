#!/usr/bin/env python3
"""Long logs in constant memory: time and peak memory of `fastarm estimate` (streaming) on a
Parquet log of ROWS rows, against `fastarm.estimate` on a 100,000-row slice already in memory
(scaled to ROWS), in one sitting. Writes a JSON file for tools/docs_tables.py.

    .venv/bin/python tools/stream_benchmark.py [--rows 5000000] [--json docs/results/stream_benchmark.json]

The log repeats the paper scenario's 715 measurement rows at 1 kHz stamps (the filter sees a
jump every 715 rows; the work per row is the same). Peak memory is the command's maximum
resident set size (getrusage of the child process, which includes what the benchmark itself held
when it started the command: the command runs first).
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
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


def in_memory_seconds(path: Path) -> float:
    table = pa.Table.from_batches([next(pq.ParquetFile(path).iter_batches(batch_size=SLICE))])
    t = table["t"].to_numpy()
    z = np.column_stack([table[c].to_numpy() for c in COLUMNS[1:5]])
    u = np.column_stack([table[c].to_numpy() for c in COLUMNS[5:]])
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        fastarm.estimate("fivebar", FILTER, "consistent", t=t, z=z, u=u)
        runs.append(time.perf_counter() - start)
    return statistics.median(runs)


def command(path: Path, output: Path) -> tuple[float, float]:
    fastarm_cli = Path(sys.executable).parent / "fastarm"
    start = time.perf_counter()
    subprocess.run([str(fastarm_cli), "estimate", str(path), "-o", str(output), "--filter", FILTER], check=True)
    elapsed = time.perf_counter() - start
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return elapsed, peak_kb / 1024


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=5_000_000)
    parser.add_argument("--json", type=Path, default=Path("results/stream_benchmark.json"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        log, output = Path(folder) / "log.parquet", Path(folder) / "est.parquet"
        write_log(log, args.rows)
        # The command first: a child's peak memory counts the parent's pages it was forked with.
        elapsed, peak_mb = command(log, output)
        memory_slice = in_memory_seconds(log)
    result = {
        "rows": args.rows,
        "filter": FILTER,
        "in_memory_slice_rows": SLICE,
        "in_memory_slice_s": memory_slice,
        "in_memory_scaled_s": memory_slice * args.rows / SLICE,
        "command_s": elapsed,
        "ratio": elapsed / (memory_slice * args.rows / SLICE),
        "peak_memory_mb": peak_mb,
        "machine": f"{platform.machine()}, {platform.system()}, Python {platform.python_version()}",
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
