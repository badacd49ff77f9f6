"""``spvmpi bench``: engine throughput and parallel efficiency, with the machine it ran on.

Throughput is measured in cell-steps per second per core (one step of one cell), for the
paper's parameters (J = 1, v0 = 1, D_r = 0.5, dt = 0.01) in the solid (p0 = 3.2) and the liquid
(p0 = 3.8), after an equilibration that is not timed. JIT compilation is timed apart. Each
figure is the median of several repeats; machines are shared and noisy, so compare ratios
within one run.

Parallel efficiency (``--parallel``) runs small jobs through :func:`spvmpi.ensemble.runner.run_job`
with 1 and 2 ranks (started with the ``mpiexec`` beside the running Python).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from spvmpi._argtypes import at_least
from spvmpi.ensemble.jobspec import CELLGPU_RATE

#: Throughput (cell-steps/s per core) of the CPU path of the public reference code cellGPU
#: (D. M. Sussman, "cellGPU: massively parallel simulations of dynamic vertex models",
#: Comput. Phys. Commun. 219, 400 (2017)). The value is not from that paper: it is a
#: measurement of cellGPU's CPU path on a machine of the kind this package is developed on
#: (about 7×10^5 at N = 100–4900, cost linear in N), made once for comparison. It is defined
#: once, as ``spvmpi.ensemble.jobspec.CELLGPU_RATE``.
REFERENCE_CELLGPU_RATE = CELLGPU_RATE
#: the two benchmark states, at J = 1, v0 = 1, D_r = 0.5, dt = 0.01
PHASES = (("solid", 3.2), ("liquid", 3.8))


def machine_info() -> dict:
    """CPU model, core count, Python and library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }


def compile_time() -> float:
    """Seconds to compile (or load from cache) the step kernels, on a tiny tissue."""
    from spvmpi import ModelParams, Tissue

    t0 = time.perf_counter()
    t = Tissue.random(16, seed=0)
    t.advance(ModelParams(p0=3.8, J=1.0), 2, rng=np.random.default_rng(0), series_every=1)
    return time.perf_counter() - t0


def throughput(sizes, phases=PHASES, block_cell_steps: float = 2e6, repeats: int = 5,
               seed: int = 1, scheme: str = "euler") -> list:
    """Cell-steps/s for every (phase, N), measured in interleaved rounds.

    All tissues are prepared (and equilibrated, untimed) first; each round then times one
    block of ``block_cell_steps / N`` steps of every configuration in turn, so that the
    drifting speed of a shared machine affects all of them alike. Returns one dict per
    configuration: the median and best rate over the rounds (wall and CPU time), the rates of
    every round, and the topology activity per step (flips, topological sub-steps, split
    steps, rebuilds)."""
    from spvmpi import ModelParams, Tissue

    runs = []
    for phase, p0 in phases:
        for n in sizes:
            params = ModelParams(p0=p0, J=1.0, v0=1.0, Dr=0.5)
            tissue = Tissue.random(n, seed=seed)
            rng = np.random.default_rng(seed)
            tissue.advance(params, max(500, int(4e5 / n)), rng=rng, scheme=scheme)
            runs.append({"phase": phase, "p0": p0, "n_cells": n, "scheme": scheme,
                         "steps": max(50, int(block_cell_steps / n)), "rates": [],
                         "cpu_rates": [], "_state": (tissue, rng, params, dict(tissue.counters))})
    for _ in range(repeats):
        for r in runs:
            tissue, rng, params, _ = r["_state"]
            t0, c0 = time.perf_counter(), time.process_time()
            tissue.advance(params, r["steps"], rng=rng, scheme=scheme)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            r["rates"].append(r["n_cells"] * r["steps"] / wall)
            r["cpu_rates"].append(r["n_cells"] * r["steps"] / max(cpu, 1e-9))
    for r in runs:
        tissue, _, _, before = r.pop("_state")
        total = repeats * r["steps"]
        r["per_step"] = {k: (tissue.counters[k] - before[k]) / total for k in tissue.counters}
        r["rate"] = statistics.median(r["rates"])
        r["best_rate"] = max(r["rates"])
        r["cpu_rate"] = statistics.median(r["cpu_rates"])
    return runs


def flatness(runs, phase: str) -> "tuple[float, float] | None":
    """Flatness of the cost per cell-step over N: (robust, within-round), None with fewer
    than two sizes.

    Robust: each round's rates are divided by their geometric mean over the sizes (which
    cancels the machine's drift between rounds), each size's median over the rounds is taken
    (which discards a block that a burst of host load slowed), and the result is the
    fastest over the slowest of those medians. Within-round: the fastest over the slowest
    rate of each round, the median over the rounds; a single noisy block in a round sets
    it, so it is biased upward on a noisy machine and bounds the robust figure from above."""
    mine = [r for r in runs if r["phase"] == phase]
    if len(mine) < 2:
        return None
    rounds = list(zip(*(r["rates"] for r in mine)))
    normalised = []
    for rates in rounds:
        gm = math.exp(sum(math.log(x) for x in rates) / len(rates))
        normalised.append([x / gm for x in rates])
    med = [statistics.median(col) for col in zip(*normalised)]
    within = statistics.median([max(rates) / min(rates) for rates in rounds])
    return max(med) / min(med), within


def _cpu_stat() -> "tuple[int, int] | None":
    """(total, steal) jiffies of the machine from /proc/stat (None where there is none)."""
    try:
        v = [int(f) for f in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    return sum(v[:8]), v[7] if len(v) > 7 else 0


def _steal_fraction(before, after) -> "float | None":
    """Share of the machine's CPU time the hypervisor gave to others between two readings."""
    if before is None or after is None or after[0] <= before[0]:
        return None
    return (after[1] - before[1]) / (after[0] - before[0])


def _mpiexec() -> "str | None":
    cand = Path(sys.executable).parent / "mpiexec"
    return str(cand) if cand.exists() else None


PARALLEL_JOBS = {
    # 8 equal tasks: 2 ranks against 1 (five alternating rounds: the machine drifts)
    "equal": {"n_cells": [100], "p0": [3.2, 3.4, 3.6, 3.8], "J": [0.5, 1.0], "steps": 60000,
              "rounds": 7},
    # mixed sizes: the makespan against the ideal (sum of task times / ranks)
    "mixed": {"n_cells": [100, 256, 400, 900], "p0": [3.2, 3.8], "J": [1.0], "steps": 20000,
              "rounds": 3},
}


#: seconds after which one benchmark job is given up (its normal makespan is 5–20 s)
PARALLEL_TIMEOUT = 600


def _job_text(name: str, job: dict, output: Path) -> str:
    return (
        f'name = "bench_{name}"\n'
        f"n_cells = {job['n_cells']}\np0 = {job['p0']}\nJ = {job['J']}\nreplicas = 1\n"
        f"seed = 7\ndt = 0.01\nequilibration_steps = 0\nproduction_steps = {job['steps']}\n"
        f'observables = ["phi"]\noutput = "{output}"\n'
    )


def _driver(spec: str, output: str) -> None:
    """Run one job through the runner and print its timings as JSON (rank 0)."""
    from spvmpi.ensemble.runner import run_job

    res = run_job(spec, output=output, progress=False)
    if res.get("per_rank") is not None:
        busy = [g["busy_s"] for g in res["per_rank"]]
        cpu = sum(t["cpu_s"] for g in res["per_rank"] for t in g["tasks"])
        print(json.dumps({**{k: res.get(k) for k in ("work_s", "ideal_s", "ranks", "status", "wall_s")},
                          "busy_s": busy, "task_cpu_s": cpu}))


#: the fixed engine workload of the machine-capacity probe (N = 100 liquid)
CAPACITY_STEPS = 40000


def _capacity_worker(start_at: float) -> None:
    """Wait for the wall-clock time ``start_at`` (so that concurrent workers overlap), run the
    capacity workload and print its wall seconds."""
    from spvmpi import ModelParams, Tissue

    t = Tissue.random(100, seed=3)
    p = ModelParams(p0=3.8, J=1.0)
    rng = np.random.default_rng(3)
    t.advance(p, 200, rng=rng)  # JIT load outside the timed block
    while time.time() < start_at:
        time.sleep(0.01)
    t0 = time.perf_counter()
    t.advance(p, CAPACITY_STEPS, rng=rng)
    print(json.dumps({"wall_s": time.perf_counter() - t0}))


def machine_capacity(rounds: int = 3) -> dict:
    """How much faster two independent single-process engine runs finish together than one
    after the other on this machine: 2 × t(alone) / t(two at once), ideally 2. On a VM whose
    two vCPUs share a physical core or are overcommitted it is less, and it bounds the
    wall-clock efficiency any two-rank job can show. Alone and paired runs alternate."""
    def launch(k: int) -> list:
        start_at = time.time() + 3.0
        procs = [subprocess.Popen([sys.executable, "-m", "spvmpi.studies.bench", "--capacity-worker",
                                   repr(start_at)], stdout=subprocess.PIPE, text=True)
                 for _ in range(k)]
        return [json.loads(pr.communicate()[0].strip().splitlines()[-1])["wall_s"] for pr in procs]

    alone, paired = [], []
    for _ in range(rounds):
        alone.append(launch(1)[0])
        paired.append(max(launch(2)))
    ratios = [2 * a / b for a, b in zip(alone, paired)]
    return {"alone_s": alone, "paired_s": paired, "capacity": statistics.median(ratios)}


def parallel_efficiency(workdir: Path) -> dict:
    """Makespans of an equal-task and a mixed-size job with 1 and 2 ranks (``mpiexec``),
    1-rank and 2-rank runs alternating over the job's ``rounds``, plus the machine's own two-process
    capacity (:func:`machine_capacity`).

    Reported per job (medians over the rounds): the wall-clock efficiency t1 / (2 t2); the
    runner's busy fraction, Σ busy / (2 · makespan) of the 2-rank runs (idle and hand-out
    time of the ranks); the efficiency on the CPU the host delivered, (task CPU seconds at 1
    rank / at 2 ranks) × busy fraction, which leaves out the time a hypervisor steals when
    both vCPUs are busy (the steal share of each run is reported too); the efficiency against
    the machine's capacity, t1 / (2 t2) · 2 / capacity; and the 2-rank makespan over the
    ideal (the sum of its task times / 2).
    """
    mpiexec = _mpiexec()
    if mpiexec is None:
        return {"skipped": "no mpiexec beside this Python"}
    out = {"machine": machine_capacity()}
    cap = out["machine"]["capacity"]
    for name, job in PARALLEL_JOBS.items():
        res = {1: [], 2: []}
        for r in range(job["rounds"]):
            for ranks in (1, 2):
                run_dir = workdir / f"run_{name}_{ranks}_{r}"
                spec = workdir / f"bench_{name}_{ranks}_{r}.toml"
                spec.write_text(_job_text(name, job, run_dir))
                cmd = [mpiexec, "-n", str(ranks), sys.executable, "-m", "spvmpi.studies.bench", "--driver",
                       str(spec), str(run_dir)]
                before = _cpu_stat()
                try:
                    proc = subprocess.run(cmd, capture_output=True, text=True,
                                          timeout=PARALLEL_TIMEOUT)
                except subprocess.TimeoutExpired:
                    return {"error": f"{' '.join(cmd)} took more than {PARALLEL_TIMEOUT} s"}
                if proc.returncode != 0:
                    return {"error": f"{' '.join(cmd)} failed: {proc.stderr[-2000:]}"}
                res[ranks].append(json.loads(proc.stdout.strip().splitlines()[-1]))
                res[ranks][-1]["steal"] = _steal_fraction(before, _cpu_stat())
        eff = [a["work_s"] / (2 * b["work_s"]) for a, b in zip(res[1], res[2])]
        busy = [sum(b["busy_s"]) / (2 * b["work_s"]) for b in res[2]]
        # the same job on the CPU the host delivered: task CPU seconds at 1 rank over those at
        # 2 ranks (per-task overhead of running beside another rank), times the busy fraction
        delivered = [a["task_cpu_s"] / b["task_cpu_s"] * f for a, b, f in zip(res[1], res[2], busy)]
        out[name] = {
            "work_1": [a["work_s"] for a in res[1]], "work_2": [b["work_s"] for b in res[2]],
            "efficiency": statistics.median(eff), "efficiencies": eff,
            "busy_fraction": statistics.median(busy),
            "efficiency_delivered_cpu": statistics.median(delivered), "delivered": delivered,
            "efficiency_vs_capacity": statistics.median(eff) * 2 / cap,
            "makespan_over_ideal": statistics.median(b["work_s"] / b["ideal_s"] for b in res[2]),
            "steal_1": [a["steal"] for a in res[1]], "steal_2": [b["steal"] for b in res[2]],
        }
    return out


#: the smallest tissue the benchmark accepts (a valid periodic tessellation at unit density)
MIN_CELLS = 16


def _percents(values) -> str:
    return ", ".join("?" if v is None else f"{100 * v:.0f}" for v in values)


def _print_throughput(args, runs) -> None:
    print(f"# {args.repeats} interleaved rounds, one block of {args.cell_steps:.3g} cell-steps per "
          "configuration each; medians (best) over the rounds")
    print()
    print("| phase | p0 | N | cell-steps/s per core (wall) | best round | (CPU time) "
          "| µs per cell-step (wall) | flips/step | sub-steps/step | split steps/step "
          "| rebuilds/step | vs cellGPU CPU |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        ps = r["per_step"]
        print(f"| {r['phase']} | {r['p0']} | {r['n_cells']} | {r['rate']:.3g} | {r['best_rate']:.3g} "
              f"| {r['cpu_rate']:.3g} | {1e6 / r['rate']:.3f} | {ps['flips']:.2f} | "
              f"{ps['substeps']:.4f} | {ps['split_steps']:.4f} | {ps['rebuilds']:.5f} | "
              f"{r['rate'] / REFERENCE_CELLGPU_RATE:.1f}× |", flush=True)
    print()


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="spvmpi bench", description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=at_least(int, MIN_CELLS), nargs="+", default=[100, 400, 900, 4900],
                    help=f"numbers of cells (each >= {MIN_CELLS})")
    ap.add_argument("--cell-steps", type=at_least(float, 1.0), default=2e6,
                    help="cell-steps per timed block (sets steps = this / N; >= 1)")
    ap.add_argument("--repeats", type=at_least(int, 1), default=5,
                    help="interleaved rounds of timed blocks (>= 1)")
    ap.add_argument("--scheme", default="euler")
    ap.add_argument("--parallel", action="store_true", help="also measure parallel efficiency")
    ap.add_argument("--parallel-only", action="store_true",
                    help="measure parallel efficiency only (no throughput table)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    ap.add_argument("--driver", nargs=2, metavar=("SPEC", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--capacity-worker", type=float, metavar="START", help=argparse.SUPPRESS)
    return ap


def _print_parallel(par: dict) -> None:
    """The parallel-efficiency lines of the report."""
    print()
    if "equal" in par:
        m = par["machine"]
        print(f"# machine: two independent engine processes at once finish "
              f"{m['capacity']:.2f}× as much per second as one (ideal 2; alone "
              f"{', '.join(f'{v:.1f}' for v in m['alone_s'])} s, paired "
              f"{', '.join(f'{v:.1f}' for v in m['paired_s'])} s)")
        for name, label in (("equal", "8 equal tasks"), ("mixed", "mixed sizes N = 100–900")):
            e = par[name]
            print(f"# parallel, {label}: makespan 1 rank "
                  f"{', '.join(f'{v:.1f}' for v in e['work_1'])} s, 2 ranks "
                  f"{', '.join(f'{v:.1f}' for v in e['work_2'])} s; wall-clock efficiency "
                  f"{100 * e['efficiency']:.0f} % (rounds: "
                  f"{', '.join(f'{100 * v:.0f}' for v in e['efficiencies'])} %); on the CPU "
                  f"the host delivered {100 * e['efficiency_delivered_cpu']:.0f} % (rounds: "
                  f"{_percents(e['delivered'])} %); against the "
                  f"machine's capacity {100 * e['efficiency_vs_capacity']:.0f} %, ranks busy "
                  f"{100 * e['busy_fraction']:.0f} % of the makespan, makespan / ideal "
                  f"{e['makespan_over_ideal']:.2f}; host steal "
                  f"{_percents(e['steal_1'])} % (1 rank), {_percents(e['steal_2'])} % (2 ranks)")
    else:
        print(f"# parallel: {par}")


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.driver:
        _driver(*args.driver)
        return 0
    if args.capacity_worker is not None:
        _capacity_worker(args.capacity_worker)
        return 0
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

    info = machine_info()
    print(f"# spvmpi bench on {info['cpu']} ({info['cores']} cores), {info['platform']}")
    print(f"# python {info['python']}, numpy {info['numpy']}, numba {info['numba']}, "
          f"load average {info['load_average']}")
    ct = compile_time()
    print(f"# JIT compile/load of the kernels: {ct:.2f} s (not included below)")
    print()
    if args.parallel_only:
        args.sizes, args.parallel = [], True
    runs = throughput(args.sizes, PHASES, args.cell_steps, args.repeats, scheme=args.scheme)
    if runs:
        _print_throughput(args, runs)
    flat = {phase: flatness(runs, phase) for phase, _ in PHASES}
    for phase, f in flat.items():
        if f is not None:
            print(f"# {phase}: cost per cell-step, slowest/fastest N = {f[0]:.2f} (per-N medians "
                  f"of the drift-normalised rounds); within single rounds {f[1]:.2f} (median)")
    out = {"machine": info, "compile_s": ct, "throughput": runs, "flatness": flat}
    if args.parallel:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            par = parallel_efficiency(Path(tmp))
        out["parallel"] = par
        _print_parallel(par)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
