"""``spvmpi accuracy [--quick] [--out DIR] [--jobs K]``: run the study and write its report.

The report (ACCURACY.md and figures/) goes to ``--out``, by default the current directory,
never into the installed package.
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys
import time
from pathlib import Path

from spvmpi._argtypes import at_least
from spvmpi.studies.accuracy.config import Config
from spvmpi.studies.accuracy.findings import fastest_text, j8_text
from spvmpi.studies.accuracy.reduced import (j8_alignment_error, stiff_alignment_demo,
                                             study_alignment, study_tethered)
from spvmpi.studies.accuracy.report import write_report
from spvmpi.studies.accuracy.spv import pool, study_free, study_spv, warm_up


def _timed(progress, label, fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    progress(f"[accuracy] {label}: {time.perf_counter() - t0:.1f} s")
    return out


def run(cfg: Config, progress=print) -> dict:
    """Every part of the study; returns the results the report is written from."""
    from spvmpi.version import __version__

    res = {"version": __version__,
           "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
           "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")}
    res["alignment"] = _timed(progress, "alignment relaxation", study_alignment, cfg)
    res["stiff_demo"] = stiff_alignment_demo()
    res["tethered"] = _timed(progress, "tethered particle", study_tethered, cfg)
    _timed(progress, "engine kernels compiled/loaded", warm_up, cfg.schemes)
    with pool(cfg.jobs) as workers:
        res["free"] = _timed(progress, "free particle (engine)", study_free, cfg, workers)
        res["spv"] = study_spv(cfg, workers, progress)
    res["fastest"] = fastest_text(cfg, res["spv"])
    res["j8"] = j8_alignment_error()
    res["j8_text"] = j8_text(cfg, res["spv"], res["j8"])
    return res


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="spvmpi accuracy",
                                 description="weak error of the step schemes against dt and wall time")
    ap.add_argument("--quick", action="store_true", help="small sweep (~1-2 min), used by the tests")
    ap.add_argument("--out", default=".", help="output directory (default: the current directory)")
    ap.add_argument("--jobs", type=at_least(int, 1), default=min(2, os.cpu_count() or 1),
                    help="worker processes (>= 1)")
    return ap


def main(argv=None) -> int:
    """Command-line entry point (see the module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--"]:  # `spvmpi <cmd> -- --opt`: the CLI passes the separator through
        argv = argv[1:]
    a = _parser().parse_args(argv)
    cfg = Config.make(quick=a.quick, jobs=a.jobs)
    t0 = time.perf_counter()
    res = run(cfg, progress=lambda m: print(m, file=sys.stderr, flush=True))
    runtime = time.perf_counter() - t0
    cmd = "spvmpi accuracy" + (" --quick" if a.quick else "") + (f" --jobs {a.jobs}" if a.jobs != 2 else "")
    path = write_report(cfg, res, Path(a.out), cmd, runtime)
    print(f"wrote {path} ({runtime:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
