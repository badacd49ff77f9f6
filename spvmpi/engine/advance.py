"""The checks and bookkeeping around one :meth:`spvmpi.engine.tissue.Tissue.advance` call:
its arguments, the record buffers it fills, and the dict it returns. Units: length √A0, time
1/(μ K_A A0).
"""
from __future__ import annotations

import math

import numpy as np

from spvmpi.engine import schemes
from spvmpi.engine import series as series_registry
from spvmpi.engine.params import ModelParams, stiffness_problem
from spvmpi.engine.structs import Records


def _is_int(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


def check_run(params, steps, dt, scheme, check_stiffness) -> None:
    """Refuse bad parameters, step count, step length or scheme with a ValueError."""
    if not isinstance(params, ModelParams):
        raise ValueError("params must be a spvmpi.ModelParams")
    if not _is_int(steps) or steps < 0:
        raise ValueError(f"steps must be an integer >= 0, got {steps!r}")
    if not isinstance(dt, (int, float, np.floating)) or not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if check_stiffness:
        problem = stiffness_problem(params.mu, params.KA, params.KP, params.A0, dt)
        if problem:
            raise ValueError(problem)
    if scheme not in schemes.SCHEMES:
        raise ValueError(f"scheme must be one of {sorted(schemes.SCHEMES)}, got {scheme!r}")


def check_recording(series_every, series, split_displacement) -> tuple[str, ...]:
    """Refuse a bad recording interval, series name or split displacement; the series tuple."""
    if not _is_int(series_every) or series_every < 0:
        raise ValueError(f"series_every must be an integer >= 0, got {series_every!r}")
    if not isinstance(split_displacement, (int, float)) or not split_displacement > 0:
        raise ValueError(f"split_displacement must be > 0, got {split_displacement!r}")
    series = tuple(series)
    known = series_registry.names()
    unknown = [s for s in series if s not in known]
    if unknown:
        raise ValueError(f"unknown series {unknown}; choose from {list(known)}")
    return series


def check_rng(rng, seed) -> np.random.Generator:
    """``rng`` itself, or a generator made from ``seed`` when ``rng`` is None."""
    if rng is None:
        return np.random.default_rng(seed)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
                         f"got {type(rng).__name__}")
    return rng


def frames_due(frame_steps, s0: int, steps: int) -> np.ndarray:
    """The frame steps within [s0, s0 + steps); ``frame_steps`` must be sorted and distinct."""
    if frame_steps is None:
        return np.zeros(0, dtype=np.int64)
    fsteps = np.asarray(frame_steps, dtype=np.int64).reshape(-1)
    if fsteps.size > 1 and not np.all(np.diff(fsteps) > 0):
        j = int(np.argmax(np.diff(fsteps) <= 0))
        raise ValueError(f"frame_steps must be sorted and distinct, got {int(fsteps[j])} "
                         f"followed by {int(fsteps[j + 1])} at position {j + 1}")
    return fsteps[(fsteps >= s0) & (fsteps < s0 + steps)]


def n_series_due(series_every: int, s0: int, steps: int) -> int:
    """How many steps s in [s0, s0 + steps) have s % series_every == 0 (0 if not recording)."""
    if series_every <= 0:
        return 0
    first = -(-s0 // series_every) * series_every
    return max(0, -(-(s0 + steps - first) // series_every)) if first < s0 + steps else 0


def make_records(series_every, series, fsteps, s0, steps, n_cells) -> Records:
    """Empty record buffers for the series and frames due in [s0, s0 + steps)."""
    n_series = n_series_due(series_every, s0, steps) if series else 0
    names = series_registry.names()
    return Records(
        series_every=int(series_every) if n_series else 0,
        flags=np.array([name in series for name in names], dtype=np.bool_),
        steps=np.zeros(n_series, dtype=np.int64),
        out=np.full((n_series, len(names)), np.nan),
        frame_steps=fsteps,
        frame_pos=np.zeros((len(fsteps), n_cells, 2)),
        frame_theta=np.zeros((len(fsteps), n_cells)),
    )


def records_from(rec: Records, ns: int, nf: int) -> Records:
    """The part of the buffers not yet filled, after ``ns`` series rows and ``nf`` frames."""
    return rec._replace(steps=rec.steps[ns:], out=rec.out[ns:], frame_pos=rec.frame_pos[nf:],
                        frame_theta=rec.frame_theta[nf:])


def results(rec: Records, series, ns: int, nf: int) -> dict:
    """The dict :meth:`Tissue.advance` returns: ``series_step``, each requested series,
    ``frame_step``, ``frame_positions`` (unwrapped), ``frame_theta``."""
    out = {"series_step": rec.steps[:ns]}
    for j, name in enumerate(series_registry.names()):
        if name in series:
            out[name] = rec.out[:ns, j].copy()
    out["frame_step"] = rec.frame_steps[:nf]
    out["frame_positions"] = rec.frame_pos[:nf]
    out["frame_theta"] = rec.frame_theta[:nf]
    return out
