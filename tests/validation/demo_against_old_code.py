"""Does today's code reproduce the demo of an older commit, bit for bit? (not collected by pytest)

Since the seeds derive from parameter values (task identity, docs/RUNNER.md), a demo run today
differs from one made by code that seeded from grid indices. This script runs the demo with
the old seed rule patched in (``Task.spawn_key`` = the grid indices) and compares every
``/series`` and ``/frames`` dataset with the task files of a run made by the old code:

    git worktree add ../old 592a046 && (cd ../old && python -m spvmpi run jobs/demo.toml --output OLD)
    python tests/validation/demo_against_old_code.py OLD NEW_OUTPUT_DIR

It prints the number of task files compared and of datasets that differ (0 = no behaviour change).
"""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np


def main(old_run: str, out: str) -> int:
    from spvmpi.ensemble import jobspec, runner

    jobspec.Task.spawn_key = property(lambda t: tuple(int(i) for i in t.grid_index))
    runner.run_job("jobs/demo.toml", output=out, use_mpi=False, progress=False)
    bad = n = 0
    for f in sorted((Path(out) / "tasks").glob("*.h5")):
        with h5py.File(f) as new:
            gi = [int(x) for x in new.attrs["grid_index"]]
            old_name = f"N{gi[0]}_p{gi[1]:03d}_J{gi[2]:03d}_r{gi[-1]:03d}.h5"  # the old task ids
            with h5py.File(Path(old_run) / "tasks" / old_name) as old:
                for g in ("series", "frames"):
                    for k in (new[g].keys() if g in new else ()):
                        if not np.array_equal(new[g][k][()], old[g][k][()]):
                            bad += 1
                            print("differs:", f.name, f"{g}/{k}")
        n += 1
    print(f"{n} task files compared with the old run, {bad} dataset differences")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
