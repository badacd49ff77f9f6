"""Stop requests: SIGTERM, SIGUSR1 (Slurm's warning signal) and SIGINT set a flag.

The runner turns a local flag into the job-wide stop flag of its work queue (see
:mod:`spvmpi.ensemble.workqueue`), which every rank reads between chunks of steps and while it
waits for the others, so a signal to any one rank stops all of them (bound: docs/RUNNER.md).
A second SIGINT raises KeyboardInterrupt at once.
"""
from __future__ import annotations

import signal
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

__all__ = ["StopFlag", "STOP_SIGNALS", "stop_signals"]

STOP_SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGINT)


@dataclass
class StopFlag:
    """The signal that asked this rank to stop (0: none)."""

    signum: int = 0

    def __bool__(self) -> bool:
        return bool(self.signum)


@contextmanager
def stop_signals(install: bool = True) -> Iterator[StopFlag]:
    """Yield a :class:`StopFlag` set by the stop signals; restore the old handlers on exit."""
    flag = StopFlag()
    old = {}

    def handler(signum, frame):  # noqa: ARG001
        if flag.signum and signum == signal.SIGINT:
            raise KeyboardInterrupt
        flag.signum = signum

    if install:
        for s in STOP_SIGNALS:
            try:
                old[s] = signal.signal(s, handler)
            except ValueError:  # not the main thread
                break
    try:
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h)
