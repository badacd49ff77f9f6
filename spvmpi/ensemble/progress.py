"""Progress lines on stderr (rank 0): one per finished task, and a tasks/rate/ETA line.

On a terminal the tasks/rate/ETA line is rewritten in place (``\\r``); elsewhere a line is
printed when the count of finished tasks changes. Names coming from files are sanitised
(:func:`printable`) so that no terminal escape sequence reaches the terminal.
"""
from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

__all__ = ["hms", "duration", "printable", "Progress", "FinishedTasks"]


def hms(s: float) -> str:
    """``h:mm:ss`` ("?" when not finite)."""
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def duration(s: float) -> str:
    """Seconds, minutes, hours or days, whichever reads best: ``"42 s"``, ``"3.5 min"``, ``"2.1 h"``."""
    if not math.isfinite(s):
        return "?"
    for unit, size, limit in (("s", 1, 120), ("min", 60, 120 * 60), ("h", 3600, 72 * 3600)):
        if s < limit * 1:
            return f"{s / size:.3g} {unit}"
    return f"{s / 86400:.3g} days"


def printable(text: Any) -> str:
    """``text`` with control characters (terminal escapes included) replaced by ``?``."""
    return "".join(c if c.isprintable() else "?" for c in str(text))


class Progress:
    """The tasks/rate/ETA line."""

    def __init__(self, n_total: int, n_pending: int, cost_pending: int, enabled: bool):
        self.n_total, self.n_prev = n_total, n_total - n_pending
        self.cost, self.enabled, self.t0 = cost_pending, enabled, time.perf_counter()
        self.tty = enabled and sys.stderr.isatty()
        self.last_done, self.last_t = -1, 0.0

    def show(self, done: int, cells: int, force: bool = False, note: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and done == self.last_done and (not self.tty or now - self.last_t < 1.0):
            return
        if force and not self.tty and done == self.last_done and not note:
            return  # the last line already said it
        self.last_done, self.last_t = done, now
        el = now - self.t0
        rate = cells / el if el > 0 else 0.0
        eta = (self.cost - cells) / rate if rate > 0 else float("inf")
        if self.cost <= 0:  # a finished run run again: nothing to do, nothing to time
            msg = f"[{self.n_prev + done}/{self.n_total} tasks] nothing left to run{note}"
        elif cells <= 0:  # no segment finished yet: no rate to show
            msg = (f"[{self.n_prev + done}/{self.n_total} tasks] starting, "
                   f"elapsed {hms(el)}{note}")
        else:
            msg = (f"[{self.n_prev + done}/{self.n_total} tasks] {rate:.3g} cell-steps/s, "
                   f"elapsed {hms(el)}, ETA {hms(max(eta, 0.0))}{note}")
        if self.tty:
            print("\r" + msg + "\033[K", end="" if not force else "\n", file=sys.stderr, flush=True)
        else:
            print(msg, file=sys.stderr, flush=True)


class FinishedTasks:
    """Rows of the tasks finished since the last look (reads only new status files). A watched
    task whose row already said done or failed when the run began (a finished task being
    extended, or run again) is reported only once its row changes, not at the first look."""

    def __init__(self, run_dir: Path, read_row: Callable[[Path, str], dict], watch: set[str]):
        self.run_dir, self.read_row, self.watch = run_dir, read_row, watch
        self.rows: dict[str, dict[str, Any]] = {}
        self.before: dict[str, dict[str, Any]] = {}
        for tid in watch:
            try:
                row = read_row(run_dir, tid)
            except (OSError, ValueError):
                continue
            if row.get("status") in ("done", "failed"):
                self.before[tid] = row

    def fresh(self) -> list[dict[str, Any]]:
        out = []
        for name in sorted(os.listdir(self.run_dir / "status")):
            tid = name[:-5]
            if not name.endswith(".json") or name.startswith("."):
                continue
            if tid in self.rows and tid not in self.before:
                continue
            try:
                row = self.read_row(self.run_dir, tid)
            except (OSError, ValueError):
                continue
            if row.get("status") in ("done", "failed"):
                self.rows[tid] = row
                if self.before.get(tid) == row:
                    continue  # the row of before the run: this task has not finished again yet
                self.before.pop(tid, None)
                out.append(row)
        return out

    def print_fresh(self, tty: bool) -> None:
        for row in self.fresh():
            if row["task_id"] not in self.watch:
                continue
            extra = f" {printable(row['reason'])}" if row.get("reason") else ""
            wall = row.get("wall_time_s")
            wall = f"{wall:.1f} s" if isinstance(wall, (int, float)) else "?"
            print(("\r\033[K" if tty else "") +  # clear the progress line first
                  f"  {row['status']:6s} {row['task_id']} (rank {row.get('rank', '?')}, {wall}){extra}",
                  file=sys.stderr, flush=True)
