"""Noise files: the Q, R (and optionally P0) a filter runs with, as TOML.

``fastarm tune`` writes one; ``fastarm estimate --noise`` reads it. Keys::

    formulation = "consistent"            # the formulation the matrices are for
    process_noise = [[...], ...]          # Q, n x n, in the state order
    process_noise_period = 0.014          # the time (s) Q is the noise of (optional)
    measurement_noise = [[...], ...]      # R, m x m, in the measurement order
    initial_covariance = [[...], ...]     # P0 (optional)

Each matrix may instead be given by its diagonal, ``process_noise_diagonal = [...]`` and so on.
A ``[learned]`` table (what ``fastarm tune`` found, and how) is for the reader and ignored.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError
from .atomic import atomic_output

__all__ = ["NoiseFile", "read_noise", "write_noise"]

MATRICES = {"process_noise": "Q", "measurement_noise": "R", "initial_covariance": "P0"}
"""The file's matrix keys, with the settings they give."""


@dataclass(frozen=True)
class NoiseFile:
    """A noise file's contents: the formulation and the matrices it gives (None where absent)."""

    formulation: str
    Q: np.ndarray | None
    R: np.ndarray | None
    P0: np.ndarray | None
    Q_period: float | None = None

    def settings(self) -> dict[str, Any]:
        """What it gives, by the names :func:`fastarm.estimate` takes."""
        return {name: value for name in ("Q", "R", "P0", "Q_period") if (value := getattr(self, name)) is not None}


def read_noise(path: str | Path) -> NoiseFile:
    """Read a noise file; :class:`DataError` naming the file and the key for anything wrong."""
    try:
        document = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as error:
        raise DataError(f"{path}: cannot read the noise file: {error.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: not a TOML file: {error}") from None
    known = {"formulation", "learned", "process_noise_period", *MATRICES, *(f"{key}_diagonal" for key in MATRICES)}
    unknown = sorted(set(document) - known)
    if unknown:
        raise DataError(f"{path}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    formulation = document.get("formulation")
    if not isinstance(formulation, str):
        raise DataError(f"{path}: 'formulation' (the formulation the matrices are for) is missing or not a string")
    matrices = {setting: _matrix(path, document, key) for key, setting in MATRICES.items()}
    if matrices["Q"] is None and matrices["R"] is None and matrices["P0"] is None:
        raise DataError(f"{path}: the file gives no matrix; give process_noise, measurement_noise or both")
    period = document.get("process_noise_period")
    if period is not None and not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise DataError(f"{path}: process_noise_period = {period!r}: must be a positive time in s")
    return NoiseFile(formulation, **matrices, Q_period=None if period is None else float(period))


def _matrix(path: str | Path, document: dict[str, Any], key: str) -> np.ndarray | None:
    full, diagonal = document.get(key), document.get(f"{key}_diagonal")
    if full is not None and diagonal is not None:
        raise DataError(f"{path}: give {key} or {key}_diagonal, not both")
    value = full if full is not None else diagonal
    if value is None:
        return None
    name = key if full is not None else f"{key}_diagonal"
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{path}: {name} must be {'rows' if full is not None else 'a list'} of numbers") from None
    expected = 2 if full is not None else 1
    if array.ndim != expected or (expected == 2 and array.shape[0] != array.shape[1]) or array.size == 0:
        raise DataError(f"{path}: {name} must be a {'square matrix' if expected == 2 else 'list'}, found {value!r}")
    if not np.all(np.isfinite(array)):
        raise DataError(f"{path}: {name} has a value that is not finite")
    return array if full is not None else np.diag(array)


def write_noise(
    path: str | Path, formulation: str, Q: np.ndarray, R: np.ndarray, Q_period: float | None, learned: dict[str, Any]
) -> None:
    """Write Q (the noise over ``Q_period`` s; None: per step) and R for ``formulation`` with the
    ``learned`` table (flat values and, under ``variance``, a list of flat tables), atomically."""
    lines = [
        "# Noise covariances for `fastarm estimate --noise`.",
        f'formulation = "{formulation}"',
        f"process_noise = {_rows(Q)}",
        *([f"process_noise_period = {_value(float(Q_period))}"] if Q_period is not None else []),
        f"measurement_noise = {_rows(R)}",
        "",
        "[learned]",
    ]
    variances = learned.get("variance", [])
    # TOML has no null: a value that is None (a standard error the log does not determine) is left out.
    lines += [f"{key} = {_value(value)}" for key, value in learned.items() if key != "variance" and value is not None]
    for entry in variances:
        lines += ["", "[[learned.variance]]"]
        lines += [f"{key} = {_value(value)}" for key, value in entry.items() if value is not None]
    with atomic_output(path) as stream:
        stream.write("\n".join(lines) + "\n")


def _rows(matrix: np.ndarray) -> str:
    return "[\n" + "".join(f"    [{', '.join(_value(float(v)) for v in row)}],\n" for row in matrix) + "]"


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'
