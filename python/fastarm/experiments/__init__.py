"""Reproductions of the papers' experiments: each writes figures, metrics.json and report.md."""

from __future__ import annotations

import json
from pathlib import Path

from ..io.atomic import atomic_output


def write_metrics_and_report(output_dir: Path, result: dict, report: str) -> None:
    """Write an experiment's ``metrics.json`` (``result``) and ``report.md`` (``report``) into
    ``output_dir``, each atomically."""
    with atomic_output(output_dir / "metrics.json") as stream:
        json.dump(result, stream, indent=2)
    with atomic_output(output_dir / "report.md") as stream:
        stream.write(report)
