"""Fuzz the measurement CSV reader (``fastarm.io.read_measurements``) with atheris.

Every input is written to a file and read back: the reader must return a valid log or raise
a ``fastarm.errors.FastarmError`` (a ``DataError`` naming the file); any other exception is a
crash. Arguments are libFuzzer's, e.g. (what ``make fuzz-smoke`` runs)::

    .venv/bin/python fuzz/python/fuzz_measurement_csv.py fuzz/corpus/measurement_csv \
        fuzz/seeds/measurement_csv -max_total_time=30
"""

import os
import sys
import tempfile

import atheris

with atheris.instrument_imports(include=["fastarm"]):
    import numpy as np

    from fastarm.errors import FastarmError
    from fastarm.io import read_measurements

FOLDER = tempfile.mkdtemp(prefix="fastarm-fuzz-csv-")
PATH = os.path.join(FOLDER, "log.csv")


def test_one_input(data: bytes) -> None:
    with open(PATH, "wb") as stream:
        stream.write(data)
    try:
        log = read_measurements(PATH)
    except FastarmError as error:
        if PATH not in str(error):
            raise AssertionError(f"the error does not name the file: {error}") from None
        return
    # What the reader accepts is a valid log.
    n = len(log.t)
    assert n > 0 and log.z.shape == (n, 4), (n, log.z.shape)
    assert np.all(np.isfinite(log.t)) and np.all(np.diff(log.t) > 0), log.t
    assert not np.any(np.isinf(log.z)), log.z
    assert log.u is None or (log.u.shape == (n, 2) and not np.any(np.isinf(log.u)))


def main() -> None:
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
