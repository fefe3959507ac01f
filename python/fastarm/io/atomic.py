"""Atomic file output: write to a temporary file beside the target, then rename.

A failed or interrupted write never leaves a partial output file behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from ..errors import DataError

__all__ = ["atomic_output", "check_folder"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_folder(path: str | os.PathLike[str]) -> Path:
    """The folder ``path`` is to be written in; raises :class:`DataError` if it does not exist.

    :func:`atomic_output` checks this itself; commands call it to fail before a long run.
    """
    folder = Path(path).parent
    if not str(folder):
        folder = Path(".")
    if not folder.is_dir():
        raise DataError(f"{path}: cannot write, folder '{folder}' does not exist")
    return folder


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """Open a temporary file next to ``path``; on success rename it onto ``path``.

    Raises :class:`DataError` if the folder does not exist or is not writable.
    """
    target = Path(path)
    folder = check_folder(target)
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except OSError as error:
        raise DataError(f"{target}: cannot write ({error.strerror})") from None
    try:
        newline = "" if "b" not in mode else None
        with os.fdopen(handle, mode, newline=newline) as stream:
            yield stream
        # mkstemp makes the file private (0600); give it the permissions a plain open() would.
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
