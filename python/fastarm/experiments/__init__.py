"""Reproductions of the papers' experiments: each writes figures, metrics.json and report.md."""
