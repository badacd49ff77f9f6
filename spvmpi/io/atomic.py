"""Atomic file replacement: write a temporary file beside the target, then rename it onto the
target (``os.replace``, atomic on POSIX), so that a reader sees either the old file or the new
one, never half a file, and a failed write leaves the old file as it was."""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_write", "temporary_name", "remove_stale_temporaries"]


def temporary_name(path: Path, pid: int | None = None) -> Path:
    """The temporary file :func:`atomic_write` writes for ``path``: ``.<name>.tmp<pid>`` beside it."""
    return path.with_name(f".{path.name}.tmp{os.getpid() if pid is None else pid}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_temporaries(folder: str | Path, suffix: str) -> list[Path]:
    """Remove the temporary files :func:`atomic_write` left in ``folder`` for targets ending in
    ``suffix`` when killed (``.<name><suffix>.tmp<pid>`` of a process no longer running on this
    host, or of this process); returns the paths removed."""
    removed = []
    for p in Path(folder).glob(f".*{suffix}.tmp*"):
        pid = p.name.rpartition(".tmp")[2]
        if not pid.isdigit() or (int(pid) != os.getpid() and _alive(int(pid))):
            continue
        try:
            p.unlink()
        except FileNotFoundError:
            continue
        removed.append(p)
    return removed


@contextmanager
def atomic_write(path: str | Path, keep_previous: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    With ``keep_previous`` an existing ``path`` is first renamed to ``path.prev``. On an
    exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        yield tmp
        if keep_previous and path.exists():
            os.replace(path, path.with_name(path.name + ".prev"))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
