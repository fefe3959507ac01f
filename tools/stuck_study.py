#!/usr/bin/env python3
"""Stuck-sensor detection measured: how soon a frozen encoder is found and released, and how
often quantized encoders on a resting joint raise a false alarm. Writes a JSON file for
tools/docs_tables.py (table `stuck-detection` of docs/estimation.md).

    .venv/bin/python tools/stuck_study.py [--seeds 60] [--json docs/results/stuck_detection.json]

Detection: the paper scenario (`fastarm.simulate(seed)`, consistent formulation, link encoders
and velocity sensors), one link encoder frozen at its reading of a random time in [2, 8] s for
1.5 s (seeded: the channel and the time are drawn from the seed). Delay = episode start − freeze
time, release = episode end − the time the reading moves again. A freeze the filter cannot see
(the joint barely moves over the detection time) counts as missed.

False alarms: the five-bar under motor PD control (`fastarm.fivebar_control.run`, a 1 rad move
in 1 s, then at rest), encoders formulation with R at the quantization's variance, for 10-, 12-
14- and 16-bit encoders, one run per seed: every episode there is false.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
from pathlib import Path

import numpy as np

import fastarm
from fastarm import fivebar, fivebar_control

FILTERS = ("ekf", "ukf")
FREEZE = 1.5
BITS = (10, 12, 14, 16)


def detection(seed: int, filter: str) -> dict:
    rng = np.random.default_rng(seed)
    channel = int(rng.integers(2))
    sim = fastarm.simulate(seed=seed)
    start = float(rng.uniform(2.0, 8.0))
    a, b = np.searchsorted(sim.t, [start, start + FREEZE])
    z = sim.measurements.copy()
    z[a:b, channel] = z[a, channel]
    result = fastarm.estimate("fivebar", filter, "consistent", t=sim.t, z=z)
    episodes = result.stuck_episodes(fivebar.MEASUREMENT_COLUMNS)
    found = [e for e in episodes if e[0] == fivebar.MEASUREMENT_COLUMNS[channel] and e[1] >= sim.t[a]]
    others = len(episodes) - len(found[:1])
    if not found:
        return {"seed": seed, "filter": filter, "missed": True, "false_episodes": others}
    _, begin, end = found[0]
    released = None if end is None or b >= sim.t.size else end - sim.t[b]
    return {
        "seed": seed,
        "filter": filter,
        "missed": False,
        "delay_s": begin - sim.t[a],
        "release_s": released,
        "false_episodes": others,
    }


def false_alarms(seed: int, bits: int) -> dict:
    run = fivebar_control.run(
        "motor-pd", "true", trajectory="move", duration=3.0, encoder_bits=bits, motor_encoders=True, seed=seed
    )
    resolution = 2 * np.pi / 2**bits
    r = np.diag([resolution**2 / 12] * 4 + [0.7**2] * 2)
    counts = {}
    for filter in ("ekf", "ukf-additive"):
        result = fastarm.estimate("fivebar", filter, "encoders", t=run.t, z=run.measurement, u=run.torque, R=r)
        counts[filter] = int(result.diagnostics["stuck_episodes"])
    return {"seed": seed, "bits": bits, "seconds": float(run.t[-1] - run.t[0]), "episodes": counts}


def summary(runs: list[dict], filter: str) -> dict:
    mine = [r for r in runs if r["filter"] == filter]
    found = [r for r in mine if not r["missed"]]
    releases = [r["release_s"] for r in found if r["release_s"] is not None]
    return {
        "filter": filter,
        "runs": len(mine),
        "found": len(found),
        "median_delay_s": statistics.median(r["delay_s"] for r in found) if found else None,
        "max_delay_s": max((r["delay_s"] for r in found), default=None),
        "median_release_s": statistics.median(releases) if releases else None,
        "max_release_s": max(releases, default=None),
        "false_episodes": sum(r["false_episodes"] for r in mine),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=60)
    parser.add_argument("--json", type=Path, default=Path("results/stuck_detection.json"))
    args = parser.parse_args()
    seeds = range(1, args.seeds + 1)
    runs = [detection(seed, f) for seed in seeds for f in FILTERS]
    rest = [false_alarms(seed, bits) for bits in BITS for seed in seeds]
    result = {
        "freeze_s": FREEZE,
        "stuck_after_s": fastarm.estimation.STUCK_AFTER,
        "detection": [summary(runs, f) for f in FILTERS],
        "false_alarms": [
            {
                "bits": bits,
                "runs": len([r for r in rest if r["bits"] == bits]),
                "seconds": sum(r["seconds"] for r in rest if r["bits"] == bits),
                "episodes": {f: sum(r["episodes"][f] for r in rest if r["bits"] == bits) for f in ("ekf", "ukf-additive")},
            }
            for bits in BITS
        ],
        "runs": runs,
        "machine": f"{platform.machine()}, {platform.system()}, Python {platform.python_version()}",
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
