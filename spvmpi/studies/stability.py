"""``spvmpi stability``: the engine on stiff, degenerate and extreme cases.

Every case either runs with all its invariants holding or is refused with a clear message
(a ``ValueError`` from the constructor or a :class:`spvmpi.engine.tissue.SimulationError` from
``Tissue.advance``). It must never produce non-finite values silently. Units: length √A0,
time 1/(μ K_A A0) (at K_A = 1); at K_A = 100 the area relaxation is 100 times faster, so an
explicit step needs dt ~100 times smaller.

Invariants checked after every run that was not refused: those of every tissue state, by the
engine's one checker :func:`spvmpi.engine.invariants.check_invariants` with its one tolerance
rule (finite state, positions in the box, Σ_i A_i = L² and A_i > 0, Σ_i F_i = 0, Σ z_i = 6N, a
valid periodic Delaunay triangulation), and two of the dynamics:

- for v0 = 0 (so D_r cannot move anything) energy non-increasing at every step:
  E_{k+1} − E_k ≤ ENERGY_RTOL · max(E_0, 1) (the exact gradient flow has dE/dt = −μ|∇E|² ≤ 0;
  a stable explicit step keeps it);
- where stated (lattices at rest), the largest displacement ≤ REST_TOL.

Each row reports the engine counters (flips, topological sub-steps, rebuilds, split steps) and
the wall time. Extra per-case diagnostics (e.g. the alignment ⟨cos(θ − φ)⟩) are listed as notes.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spvmpi import ModelParams, Tissue
from spvmpi.engine.params import stiffness_numbers
from spvmpi.engine import invariants as _invariants
from spvmpi.engine.tissue import SimulationError
from spvmpi.studies.stability_cases import (  # noqa: F401 - re-exported
    Case, Reading, angular_diffusion, cases, hexagonal_lattice, note_text, square_lattice,
)

RTOL = _invariants.RTOL
ENERGY_RTOL = 1e-10
REST_TOL = 1e-9


# ======================================================================================
# reading the table: the method in fixed words (with each case, stability_cases), every
# result computed from the run
# ======================================================================================
def _stiffness(r) -> str:
    """μ K_A A0 dt and μ K_P dt of a case that was built."""
    if r.params is None:
        return ""
    p = r.params
    st = stiffness_numbers(p.mu, p.KA, p.KP, p.A0, r.case.dt)
    return f"μ K_A A0 dt = {st['KA']:.3g}, μ K_P dt = {st['KP']:.3g}: "


def _verdict(r) -> str:
    """What happened to one case, in a few words with its measured values."""
    if r.outcome == "refused":
        return "refused" + (" by the constructor" if r.message.startswith("constructor") else
                            f" ({r.message.split(':', 1)[0]})")
    if r.outcome == "FAILED":
        return "ran, " + r.message + (f" (largest energy rise {r.invariants['E non-increasing'][1]:.2g})"
                                      if "E non-increasing" in r.message else "")
    parts = ["every invariant held"]
    if "E non-increasing" in r.invariants:
        parts.append(f"energy non-increasing (largest step change {r.invariants['E non-increasing'][1]:.2g})")
    if "at rest" in r.invariants:
        parts.append(f"max displacement {r.invariants['at rest'][1]:.2g}")
    if r.counters.get("split_steps"):
        parts.append(f"{r.counters['split_steps']} split steps")
    if r.note_values:
        parts.append(r.notes)
    return ", ".join(parts)


def _this_run(rows, stiffness=False) -> str:
    """What happened to one group's cases in this run."""
    if not rows:
        return " (No such case in this run.)"
    return " In this run: " + "; ".join(
        f"{r.case.name}: {_stiffness(r) if stiffness else ''}{_verdict(r)}" for r in rows) + "."


def findings(results) -> list[str]:
    """'Reading the table': for each group of cases (each :class:`Reading` of :func:`cases`, in
    table order), the method (fixed words) followed by what happened to its cases in this run
    (computed)."""
    L = ["## Reading the table\n"]
    for reading in dict.fromkeys(c.reading for c in cases() if c.reading is not None):
        rows = [r for r in results if r.case.reading == reading]
        L.append(f"- {reading.text}{_this_run(rows, stiffness=reading.stiffness)}")
    return L + [""]


# ======================================================================================
# running and checking
# ======================================================================================
def check_invariants(t: Tissue, p: ModelParams) -> dict:
    """The invariants of a tissue state: name → (ok, value), by the engine's one checker
    (:func:`spvmpi.engine.invariants.check_invariants`, its tolerance rule :data:`RTOL`)."""
    return _invariants.check_invariants(t, p)


@dataclass
class Result:
    case: Case
    outcome: str  # "passed" | "refused" | "FAILED"
    message: str
    invariants: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)
    wall: float = 0.0
    note_values: dict = field(default_factory=dict)
    params: ModelParams | None = None

    @property
    def notes(self) -> str:
        return note_text(self.note_values)

    @property
    def as_expected(self) -> bool:
        want = {"pass": "passed", "refuse": "refused", "unstable": "FAILED"}[self.case.expect]
        return self.outcome == want


def _advance_kwargs(case: Case) -> dict:
    kw = {} if case.check_stiffness else {"check_stiffness": False}
    if case.split_displacement is not None:
        kw["split_displacement"] = case.split_displacement
    return kw


def _run_checks(case, tissue, p, rec, start) -> dict:
    """Invariants after the run, plus the energy trace (v0 = 0) and the rest check."""
    x_start, e_start = start
    inv = check_invariants(tissue, p)
    if p.v0 == 0.0 and inv["finite"][0]:
        e = np.append(rec["energy"], tissue.energy(p))
        rise = float(np.max(np.diff(e))) if len(e) > 1 else 0.0
        tol = ENERGY_RTOL * max(e[0], 1.0)
        inv["E non-increasing"] = (bool(np.all(np.isfinite(e))) and rise <= tol, rise)
        inv["E: start → end"] = (True, f"{e_start:.4g} → {e[-1]:.4g}")
    if case.at_rest and inv["finite"][0]:
        dmax = float(np.max(np.linalg.norm(tissue.unwrapped_positions - x_start, axis=1)))
        inv["at rest"] = (dmax <= REST_TOL, dmax)
    return inv


def run_case(case: Case) -> Result:
    """Run one case; never raises for engine refusals (they become the outcome)."""
    t0 = time.perf_counter()
    try:
        tissue, p = case.build()
    except ValueError as exc:
        return Result(case, "refused", f"constructor: {exc}", wall=time.perf_counter() - t0)
    start = (tissue.unwrapped_positions, tissue.energy(p))
    theta_start = tissue.theta
    try:
        rec = tissue.advance(p, case.steps, dt=case.dt, seed=case.seed, scheme=case.scheme,
                             series_every=1 if p.v0 == 0.0 else 0, series=("energy",),
                             **_advance_kwargs(case))
    except (SimulationError, ValueError) as exc:
        return Result(case, "refused", f"{type(exc).__name__}: {exc}", counters=dict(tissue.counters),
                      wall=time.perf_counter() - t0, params=p)
    wall = time.perf_counter() - t0
    inv = _run_checks(case, tissue, p, rec, start)
    failed = [k for k, v in inv.items() if not v[0]]
    notes = case.note(tissue, p, theta_start, case.steps * case.dt) if case.note and inv["finite"][0] else {}
    return Result(case, "FAILED" if failed else "passed", "violated: " + ", ".join(failed) if failed else "",
                  invariants=inv, counters=dict(tissue.counters), wall=wall, note_values=notes, params=p)


def _inv_text(inv: dict) -> str:
    parts = []
    for k, (ok, val) in inv.items():
        if k in ("finite", "E finite"):
            continue
        if k.startswith("E:"):
            parts.append(f"{k} {val}")
            continue
        mark = "✓" if ok else "✗"
        if isinstance(val, float):
            parts.append(f"{k} {mark} ({val:.1e})")
        elif val is None or isinstance(val, (int, np.integer)):
            parts.append(f"{k} {mark}")
        else:
            parts.append(f"{k} {mark} ({val})")
    return "; ".join(parts)


def table(results: list[Result]) -> list[str]:
    L = ["| case | parameters | scheme, dt × steps | outcome | invariants | flips / substeps / rebuilds / split_steps | wall (s) | notes |",
         "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        c = r.case
        cnt = r.counters
        cs = (f"{cnt.get('flips', 0)} / {cnt.get('substeps', 0)} / {cnt.get('rebuilds', 0)} / "
              f"{cnt.get('split_steps', 0)}") if cnt else "—"
        if r.outcome == "refused":
            out = f"refused: {r.message}".replace("|", "\\|")
        elif r.outcome == "passed":
            out = "passed"
        else:
            out = f"**FAILED** ({r.message})"
        if not r.as_expected:
            out += f" (UNEXPECTED: the case expects {c.expect})"
        elif c.expect == "unstable":
            out += " — known limitation, detected by the suite"
        L.append(f"| {c.name} | {c.params_text} | {c.scheme}, {c.dt:g} × {c.steps} | {out} | "
                 f"{_inv_text(r.invariants) or '—'} | {cs} | {r.wall:.2f} | {r.notes} |")
    return L


def write_report(results, path: Path, command: str, runtime: float):
    from spvmpi.version import __version__

    L = ["# Stability suite\n",
         f"Produced by `{command}` (spvmpi {__version__}, total {runtime:.0f} s, load average "
         f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; the machine is shared, so wall times "
         "are indicative). Module: `spvmpi/studies/stability.py`. Units: length √A0, "
         "time 1/(μ K_A A0) at K_A = 1.\n",
         "Invariants checked after each run that was not refused (`spvmpi.engine.invariants`, one "
         f"tolerance RTOL = {RTOL:g}): finite state, positions in the box; "
         f"|ΣA − L²| ≤ {RTOL:g}·L², every A > 0; max|ΣF| ≤ {RTOL:g}·√N·max(1, max|F|); Σz = 6N; "
         "`count_non_delaunay == 0`; for v0 = 0 energy non-increasing at every step, "
         f"E_(k+1) − E_k ≤ {ENERGY_RTOL:g}·max(E_0, 1) (value shown: largest rise); for lattices at "
         f"rest max displacement ≤ {REST_TOL:g}. A refused case is refused by the engine "
         "(ValueError from the constructor, SimulationError from `Tissue.advance`) with the "
         "message shown.\n"]
    L.extend(table(results))
    L.append("")
    L.extend(findings(results))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(L) + "\n")


def main(argv=None) -> int:
    """``spvmpi stability [--quick] [--out FILE]``: run the cases, print and write the table."""
    ap = argparse.ArgumentParser(prog="spvmpi stability", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="only the fast subset")
    ap.add_argument("--out", default="STABILITY.md", help="Markdown file (default STABILITY.md in "
                    "the current directory; '-' to skip writing)")
    ap.add_argument("--case", action="append", default=None, help="run only cases whose name contains this")
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--"]:  # `spvmpi <cmd> -- --opt`: the CLI passes the separator through
        argv = argv[1:]
    a = ap.parse_args(argv)
    sel = [c for c in cases() if (c.fast or not a.quick)]
    if a.case:
        sel = [c for c in sel if any(k in c.name for k in a.case)]
    from spvmpi.studies.accuracy import warm_up

    t0 = time.perf_counter()
    warm_up()  # compile once, so that the first case's wall time is not the JIT's
    print(f"[stability] engine kernels compiled/loaded: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    t0 = time.perf_counter()
    results = []
    for c in sel:
        r = run_case(c)
        results.append(r)
        print(f"[stability] {c.name}: {r.outcome} {r.message} ({r.wall:.2f} s)", file=sys.stderr, flush=True)
    runtime = time.perf_counter() - t0
    print("\n".join(table(results)))
    if a.out != "-":
        out = Path(a.out)
        cmd = "spvmpi stability" + (" --quick" if a.quick else "")
        write_report(results, out, cmd, runtime)
        print(f"wrote {out}")
    bad = [r for r in results if not r.as_expected]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
