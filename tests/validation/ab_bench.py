"""Interleaved A/B timing of two engine trees in separate processes (not a pytest module).

    python tests/validation/ab_bench.py --a /work/base --b . [--rounds 31] [--n 400]

Each tree runs in its own worker process (PYTHONPATH = that tree); a third worker runs tree B
again as the A/A control. Each worker holds a solid (p0 = 3.2) and a liquid (p0 = 3.8) tissue
of N cells (J = 1, v0 = 1, D_r = 0.5, dt = 0.01, the paper's parameters), warmed up for 200
steps. Per round and phase every worker times one block of ``--block`` cell-steps, one worker
at a time, the order rotating from round to round. Printed: per phase the median rate of each
worker, and the medians of the paired per-round ratios B/A, B'/A and B'/B (the control).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

WORKER = r'''
import json, os, sys, time
import numpy as np
import spvmpi
if os.path.exists(os.path.join(os.path.dirname(spvmpi.__file__), "tissue.py")):
    from spvmpi.tissue import Tissue          # the flat layout before the redesign
else:
    from spvmpi.engine.tissue import Tissue
n, steps = int(sys.argv[1]), int(sys.argv[2])
tissues = {}
for phase, p0 in (("solid", 3.2), ("liquid", 3.8)):
    t = Tissue.random(n, seed=11)
    rng = np.random.default_rng(12)
    p = spvmpi.ModelParams(p0=p0, J=1.0, v0=1.0, Dr=0.5)
    t.advance(p, 200, dt=0.01, rng=rng)
    tissues[phase] = (t, p, rng)
print(json.dumps({"ready": spvmpi.__file__}), flush=True)
for line in sys.stdin:
    t, p, rng = tissues[line.strip()]
    t0 = time.perf_counter()
    t.advance(p, steps, dt=0.01, rng=rng)
    print(json.dumps({"rate": n * steps / (time.perf_counter() - t0)}), flush=True)
'''


def _worker(tree: str, n: int, steps: int) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(tree), NUMBA_NUM_THREADS="1",
               OMP_NUM_THREADS="1")
    p = subprocess.Popen([sys.executable, "-c", WORKER, str(n), str(steps)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=env, cwd=os.path.abspath(tree))
    print(f"# worker {tree}: {json.loads(p.stdout.readline())['ready']}", flush=True)
    return p


def _time(p: subprocess.Popen, phase: str) -> float:
    p.stdin.write(phase + "\n")
    p.stdin.flush()
    return json.loads(p.stdout.readline())["rate"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", required=True, help="tree of engine A (the reference)")
    ap.add_argument("--b", required=True, help="tree of engine B")
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=31)
    ap.add_argument("--block", type=int, default=1_000_000, help="cell-steps per timed block")
    args = ap.parse_args()
    steps = max(1, args.block // args.n)
    workers = {"A": _worker(args.a, args.n, steps), "B": _worker(args.b, args.n, steps),
               "B'": _worker(args.b, args.n, steps)}
    names = list(workers)
    rates = {(w, ph): [] for w in names for ph in ("solid", "liquid")}
    for r in range(args.rounds):
        order = names[r % 3:] + names[:r % 3]
        if r % 2:
            order.reverse()
        for ph in ("solid", "liquid"):
            for w in order:
                rates[w, ph].append(_time(workers[w], ph))
    for p in workers.values():
        p.stdin.close()
        p.wait()
    print(f"# N = {args.n}, {args.rounds} rounds, blocks of {steps} steps ({steps * args.n} cell-steps)")
    for ph in ("solid", "liquid"):
        med = {w: statistics.median(rates[w, ph]) for w in names}
        ab = statistics.median(b / a for a, b in zip(rates["A", ph], rates["B", ph]))
        aa = statistics.median(c / b for b, c in zip(rates["B", ph], rates["B'", ph]))
        ab2 = statistics.median(c / a for a, c in zip(rates["A", ph], rates["B'", ph]))
        a, b, c = (med[w] for w in names)
        print(f"{ph}: median rate A {a:.3g}, B {b:.3g}, B' {c:.3g} cell-steps/s; "
              f"paired B/A {ab:.3f} and B'/A {ab2:.3f}, control B'/B {aa:.3f}")


if __name__ == "__main__":
    main()
