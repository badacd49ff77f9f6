"""The folder lock: one ``spvmpi run`` per run folder at a time.

``RUN_DIR/.lock`` is created exclusively (``O_CREAT | O_EXCL``) by rank 0 before anything else
is written, and holds the holder's host, pid and start time. Rank 0 refreshes its modification
time at least every :data:`HEARTBEAT_S` seconds while the run goes on, and removes it at the end.
A lock is stale, and is taken over, when its holder is on this host and its pid is gone, or when
it has not been refreshed for :data:`STALE_S` seconds (a run killed on another node).
A holder that is still there is given 2 s to go (a run killed just before).
"""
from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

__all__ = ["FolderLock", "LockedError", "HEARTBEAT_S", "STALE_S", "LOCK_NAME"]

LOCK_NAME = ".lock"
HEARTBEAT_S = 20.0
#: longer than a first Numba compilation (about 2 min), during which rank 0 cannot refresh it
STALE_S = 600.0


class LockedError(RuntimeError):
    """Another run holds the folder (message names the holder)."""


def _alive(pid: int) -> bool:
    """True while ``pid`` runs on this host (a zombie, killed but not yet reaped, is dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        pass
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True  # no /proc: trust kill(0)
    return state not in ("Z", "X")


def _read(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _stale(path: Path, holder: dict) -> bool:
    try:
        age = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return True
    if holder.get("host") == socket.gethostname() and isinstance(holder.get("pid"), int):
        return not _alive(holder["pid"]) or holder["pid"] == os.getpid()
    return age > STALE_S


class FolderLock:
    """Acquire with :meth:`acquire` (raises :class:`LockedError`), refresh with :meth:`beat`,
    release with :meth:`release`."""

    def __init__(self, run_dir: str | Path):
        self.path = Path(run_dir) / LOCK_NAME
        self.held = False
        self.last_beat = 0.0

    def acquire(self) -> None:
        me = {"host": socket.gethostname(), "pid": os.getpid(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _read(self.path)
                if not _stale(self.path, holder) and not self._dies_soon(holder):
                    raise LockedError(f"{self.path.parent} is in use by another run (host "
                                      f"{holder.get('host', '?')}, pid {holder.get('pid', '?')}, "
                                      f"since {holder.get('started', '?')}); wait for it, or remove "
                                      f"{self.path} if that run is dead") from None
                self.path.unlink(missing_ok=True)  # stale: a killed run's
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(me))
            self.held, self.last_beat = True, time.time()
            return
        raise LockedError(f"could not take the lock {self.path}")

    def _dies_soon(self, holder: dict) -> bool:
        """A holder killed a moment ago may take a second to go: wait for it that long."""
        for _ in range(20):
            time.sleep(0.1)
            if _stale(self.path, holder):
                return True
        return False

    def beat(self) -> None:
        """Refresh the lock's modification time (at most every HEARTBEAT_S / 2 seconds)."""
        now = time.time()
        if self.held and now - self.last_beat > HEARTBEAT_S / 2:
            try:
                os.utime(self.path)
            except OSError:
                pass
            self.last_beat = now

    def release(self) -> None:
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False
