"""Parts A3 and B: runs of the real engine, on a pool of worker processes.

A3 free active particles (K_A = K_P = 0, so F = 0 and φ_i = θ_i); B the SPV observables at
N = 64 (MSD at a fixed lag in the centre-of-mass frame, φ, q and
D_self = [MSD(τ2) − MSD(τ1)] / (4 D0 (τ2 − τ1)), D0 = v0²/(2 D_r)), every (scheme, dt) run
started from the same equilibrated state with the same seed (common random numbers). Units:
length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from spvmpi.analysis.motion import msd
from spvmpi.analysis.schedule import pair_frames_by_lag
from spvmpi.studies.accuracy import exact
from spvmpi.studies.accuracy.config import OBSERVABLES, Config, expected_order, scheme_names, uses_heun_positions
from spvmpi.studies.accuracy.fits import fit_order, richardson_joint, spv_dt_for_1pct


class _SerialPool:
    """In-process stand-in for a process pool (``--jobs 1``)."""

    def map(self, fn, args):
        return [fn(a) for a in args]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def pool(jobs: int):
    """Worker processes (spawned, so that no Numba or threading state is forked)."""
    if jobs <= 1:
        return _SerialPool()
    import multiprocessing

    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))


def warm_up(schemes=None):
    """Compile (or load from the Numba cache) the engine kernels once in this process, for
    every scheme, so that worker processes started afterwards find them in the cache."""
    from spvmpi import ModelParams, Tissue

    for kw in (dict(), dict(KA=0.0, KP=0.0)):
        for s in schemes or scheme_names():
            t = Tissue.random(16, seed=0)
            t.advance(ModelParams(p0=3.8, J=1.0, **kw), 3, dt=0.01, seed=0, scheme=s,
                      series_every=1, series=("phi", "q"), frame_steps=[0, 1])


# ---- A3 -------------------------------------------------------------------------------------
def _free_run(args):
    """One engine run of free active particles: (Σ_i |Δr_i|², Σ_i |Δr_i|⁴, N, wall time)."""
    from spvmpi import ModelParams, Tissue

    n_cells, scheme, dt, n, seed = args
    p = ModelParams(p0=3.8, J=1.0, v0=1.0, Dr=0.5, KA=0.0, KP=0.0)
    t = Tissue.random(n_cells, seed=seed + 1000)
    x0 = t.unwrapped_positions
    t0 = time.perf_counter()
    t.advance(p, n, dt=dt, seed=seed, scheme=scheme)
    wall = time.perf_counter() - t0
    d2 = np.sum((t.unwrapped_positions - x0) ** 2, axis=1)
    return float(d2.sum()), float((d2 * d2).sum()), len(d2), wall


def _free_row(cfg, s, dt, got, ex):
    """Mean MSD over all (independent) cells of all replicas of one (scheme, dt)."""
    m = sum(g[2] for g in got)
    mean = sum(g[0] for g in got) / m
    var = sum(g[1] for g in got) / m - mean * mean
    pred = exact.scheme_free_msd(int(round(cfg.free_t / dt)), dt, 1.0, 0.5, uses_heun_positions(s))
    return dict(scheme=s, dt=dt, value=mean, sigma=math.sqrt(var / (m - 1)), error=mean - ex,
                scheme_bias=pred - ex, wall=float(sum(g[3] for g in got)))


def study_free(cfg: Config, workers) -> dict:
    """A3: the real engine with K_A = K_P = 0 (J = 1 has no effect since φ_i = θ_i), MSD at
    t = free_t from random positions, one seed per replica; the error bar is the standard error
    over all independent cells."""
    ex = float(exact.free_abp_msd(cfg.free_t, 1.0, 0.5))
    keys, args = [], []
    for s in cfg.schemes:
        for dt in cfg.free_dts:
            for r in range(cfg.free_replicas):
                keys.append((s, dt))
                args.append((cfg.free_cells, s, dt, int(round(cfg.free_t / dt)), cfg.seed + r))
    outs = list(workers.map(_free_run, args))
    rows = [_free_row(cfg, s, dt, [o for k, o in zip(keys, outs) if k == (s, dt)], ex)
            for s in cfg.schemes for dt in cfg.free_dts]
    return dict(name="free", exact=ex, rows=rows,
                label=f"free active particle MSD(t={cfg.free_t:g}) via the engine (K_A = K_P = 0, "
                      f"N = {cfg.free_cells}, {cfg.free_replicas} replicas)")


# ---- B --------------------------------------------------------------------------------------
def _spv_equilibrate(args):
    """Equilibrated state of one replica (Euler, dt = 0.01)."""
    from spvmpi import ModelParams, Tissue

    n, p0, J, t_eq, seed = args
    t = Tissue.random(n, seed=seed)
    t.advance(ModelParams(p0=p0, J=J), int(round(t_eq / 0.01)), dt=0.01, seed=seed + 1, scheme="euler")
    return t.state()


def _msd_at(frames, lags):
    """MSD (centre-of-mass frame, all origins) at each lag in frames, by the analysis package."""
    steps = np.arange(len(frames), dtype=np.int64)
    curve = msd(frames, steps, 1.0, pairs=pair_frames_by_lag(steps, lags=lags))
    return dict(zip(curve.lag_steps.tolist(), curve.value.tolist()))


def _spv_run(args):
    """One production run: observables and wall time of (case, replica, scheme, dt)."""
    from spvmpi import ModelParams, Tissue

    state, p0, J, scheme, dt, t_prod, seed, sdt, fdt, lag, lags = args
    p = ModelParams(p0=p0, J=J)
    t = Tissue.from_state(state)
    nsteps = int(round(t_prod / dt))
    frames = np.arange(t.step, t.step + nsteps + 1, int(round(fdt / dt)))
    t0 = time.perf_counter()
    rec = t.advance(p, nsteps, dt=dt, seed=seed, scheme=scheme, series_every=int(round(sdt / dt)),
                    series=("phi", "q"), frame_steps=frames)
    wall = time.perf_counter() - t0
    k = [int(round(tau / fdt)) for tau in (lag, *lags)]
    m = _msd_at(rec["frame_positions"], k)
    D0 = p.v0 ** 2 / (2 * p.Dr)
    return dict(msd=m[k[0]], phi=float(np.mean(rec["phi"])), q=float(np.mean(rec["q"])),
                dself=(m[k[2]] - m[k[1]]) / (4 * D0 * (lags[1] - lags[0])), wall=wall,
                cell_steps=nsteps * t.n_cells, counters=dict(t.counters))


def _observable(cfg, raw, obs, label):
    """Values, replica errors, joint Richardson reference and per-scheme bias fits of one
    observable of one case."""
    vals = {s: np.array([np.mean([o[obs] for o in raw[(s, dt)]]) for dt in cfg.spv_dts])
            for s in cfg.schemes}
    sig = {s: np.array([np.std([o[obs] for o in raw[(s, dt)]], ddof=1) / math.sqrt(len(raw[(s, dt)]))
                        for dt in cfg.spv_dts]) for s in cfg.schemes}
    x0, s0, coefs = richardson_joint(cfg.spv_dts, vals, sig)
    per = {}
    for s in cfg.schemes:
        err = vals[s] - x0
        tot = np.hypot(sig[s], s0)
        order, C, npts = fit_order(cfg.spv_dts, err, tot)
        dt1, how = spv_dt_for_1pct(cfg.spv_dts, err, tot, x0, order, C, npts, expected_order("spv", s))
        per[s] = dict(values=vals[s], sigmas=sig[s], errors=err, order=order, npts=npts,
                      dt_1pct=dt1, dt_1pct_how=how, bias_model=tuple(float(c) for c in coefs[s]))
    return dict(label=label, ref=x0, ref_sigma=s0, schemes=per)


def _spv_case(cfg, workers, ci, name, p0, J):
    seeds = [cfg.seed + 100 * ci + 10 * r for r in range(cfg.spv_replicas)]
    states = list(workers.map(_spv_equilibrate, [(cfg.spv_cells, p0, J, cfg.spv_t_eq, s) for s in seeds]))
    keys = [(s, dt) for s in cfg.schemes for dt in cfg.spv_dts]
    args = [(st, p0, J, s, dt, cfg.spv_t_prod, seeds[r] + 7, cfg.series_dt, cfg.frame_dt,
             cfg.msd_lag, cfg.dself_lags) for r, st in enumerate(states) for s, dt in keys]
    outs = list(workers.map(_spv_run, args))
    raw = {key: [] for key in keys}
    for a, o in zip(args, outs):
        raw[(a[3], a[4])].append(o)
    case = dict(name=name, p0=p0, J=J, raw=raw,
                observables={obs: _observable(cfg, raw, obs, label) for obs, label in OBSERVABLES})
    case["wall"] = {key: float(np.sum([o["wall"] for o in raw[key]])) for key in keys}
    case["cell_steps"] = {key: float(np.sum([o["cell_steps"] for o in raw[key]])) for key in keys}
    return case


def study_spv(cfg: Config, workers, progress=print) -> list:
    """Part B: every case × replica × scheme × dt, on the worker pool ``workers``."""
    results = []
    for ci, (name, p0, J) in enumerate(cfg.spv_cases):
        t0 = time.perf_counter()
        results.append(_spv_case(cfg, workers, ci, name, p0, J))
        progress(f"[accuracy] SPV case {name}: {time.perf_counter() - t0:.1f} s")
    return results
