"""The folder lock: one ``spvmpi run`` per run folder at a time.

``RUN_DIR/.lock`` is created exclusively (``O_CREAT | O_EXCL``) by rank 0 before anything else
is written, and holds the holder's host, pid and start time. Rank 0 refreshes its modification
time at least every :data:`HEARTBEAT_S` seconds while the run goes on, and removes it at the end.
A lock is stale, and is taken over, when its holder is on this host and its pid is gone, or when
it has not been refreshed for :data:`STALE_S` seconds (a run killed on another node).
A holder that is still there is given 2 s to go (a run killed just before).

Shards (``spvmpi run --shard i/n``) share a folder: each holds ``RUN_DIR/.lock.shard-i-of-n``
instead, so two runs of the same shard still refuse each other. A shard refuses to start while a
whole-job run holds ``.lock`` or a shard of another count n is live (their shares overlap), and a
whole-job run refuses while any shard is live. Checking the others and taking one's own lock are
two steps: two runs started within the same instant may both pass (documented in docs/RUNNER.md).
"""
from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

__all__ = ["FolderLock", "LockedError", "HEARTBEAT_S", "STALE_S", "LOCK_NAME", "shard_lock_name",
           "live_locks"]

LOCK_NAME = ".lock"
HEARTBEAT_S = 20.0
#: longer than a first Numba compilation (about 2 min), during which rank 0 cannot refresh it
STALE_S = 600.0


def shard_lock_name(shard: tuple[int, int] | None) -> str:
    """``.lock`` for a whole-job run, ``.lock.shard-i-of-n`` for shard (i, n)."""
    return LOCK_NAME if shard is None else f"{LOCK_NAME}.shard-{shard[0]}-of-{shard[1]}"


def live_locks(run_dir: str | Path) -> dict[str, dict]:
    """The folder's locks whose holders are alive (not stale): {file name: holder}."""
    out = {}
    for p in sorted(Path(run_dir).glob(LOCK_NAME + "*")):
        holder = _read(p)
        if not _stale(p, holder):
            out[p.name] = holder
    return out


def _holder_text(path: Path, holder: dict) -> str:
    return (f"{path.parent} is in use by another run ({path.name}: host {holder.get('host', '?')}, "
            f"pid {holder.get('pid', '?')}, since {holder.get('started', '?')}); wait for it, or "
            f"remove {path} if that run is dead")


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

    def __init__(self, run_dir: str | Path, shard: tuple[int, int] | None = None):
        self.path = Path(run_dir) / shard_lock_name(shard)
        self.shard = shard
        self.held = False
        self.last_beat = 0.0  # time.monotonic() of the last heartbeat

    def _others(self) -> None:
        """Refuse when a live lock of another run conflicts with this one's tasks."""
        mine = shard_lock_name(self.shard)
        for name, holder in live_locks(self.path.parent).items():
            if name == mine:
                continue  # the same lock: acquire's own checks decide
            other_shard = name != LOCK_NAME
            if self.shard is None or not other_shard or not name.endswith(f"-of-{self.shard[1]}"):
                raise LockedError(_holder_text(self.path.parent / name, holder))

    def acquire(self) -> None:
        self._others()
        me = {"host": socket.gethostname(), "pid": os.getpid(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _read(self.path)
                if not _stale(self.path, holder) and not self._dies_soon(holder):
                    raise LockedError(_holder_text(self.path, holder)) from None
                self.path.unlink(missing_ok=True)  # stale: a killed run's
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(me))
            self.held, self.last_beat = True, time.monotonic()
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
        """Refresh the lock's modification time (at most every HEARTBEAT_S / 2 seconds, paced
        by the monotonic clock: a wall clock set back cannot stop the heartbeat)."""
        now = time.monotonic()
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
