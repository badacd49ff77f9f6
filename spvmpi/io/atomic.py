"""Atomic file replacement: write a temporary file beside the target, then rename it onto the
target (``os.replace``, atomic on POSIX), so that a reader sees either the old file or the new
one, never half a file, and a failed write leaves the old file as it was."""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_write"]


@contextmanager
def atomic_write(path: str | Path, keep_previous: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    With ``keep_previous`` an existing ``path`` is first renamed to ``path.prev``. On an
    exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        yield tmp
        if keep_previous and path.exists():
            os.replace(path, path.with_name(path.name + ".prev"))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
