"""Per-task computation of the registered observables (:data:`spvmpi.observables.OBSERVABLES`).

:class:`TaskData` wraps one task file (:class:`analysis.load.TaskHandle`) and the analysis
choices; it reads series and frames on first use and caches what several observables share
(the frame pairs, the positions, the MSD, the overlap values), so each compute function below
stays a few lines. Every compute function takes a TaskData and returns ``{output: value}`` with
values :class:`analysis.stats.Estimate` (scalars), :class:`analysis.motion.LagCurve` (curves)
or a maps dict. Units: length √A0, time 1/(μ K_A A0), energy K_A A0².
"""
from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from .motion import LagCurve, alpha2_theta, chi4 as chi4_curve, d0_free, d_self as d_self_fit
from .motion import d_self_origin_jackknife
from .moments import order_moments
from .motion import msd as msd_curve, msd_theta as msd_theta_curve, overlap_pairs, tau_q
from .schedule import pair_frames_by_lag, select_log_lags, thin_pairs
from .stats import Estimate, time_average
from .structure import correlation_parallel_perp, mss_nn as mss_nn_curve, tau_cage
from .structure import time_averaged_map
from .vicsek import vicsek_stats
from . import melting as _melting


class TaskData:
    """One task's raw data, read lazily, and the shared intermediate results of its analysis."""

    def __init__(self, handle, cfg):
        self.handle, self.cfg = handle, cfg
        at = handle.attrs
        self.N = int(at.get("n_cells"))
        self.dt = float(at.get("dt"))
        self.box = float(at.get("box_size", math.sqrt(self.N)))
        self.v0, self.Dr = float(at.get("v0", 1.0)), float(at.get("Dr", 0.5))
        self.D0 = cfg.D0 if cfg.D0 is not None else d0_free(self.v0, self.Dr)
        self.extra: dict = {}

    @property
    def meta(self) -> dict:
        at = self.handle.attrs
        return dict(task_id=self.handle.task_id, path=str(self.handle.path), N=self.N,
                    p0=float(at["p0"]), J=float(at["J"]), replica=int(at.get("replica", 0)),
                    dt=self.dt, box=self.box, v0=self.v0, Dr=self.Dr, D0=self.D0,
                    KA=float(at.get("KA", 1.0)), KP=float(at.get("KP", 1.0)),
                    A0=float(at.get("A0", 1.0)), mu=float(at.get("mu", 1.0)),
                    scheme=str(at.get("scheme", "euler")))

    # ---- raw data -------------------------------------------------------------------------
    @cached_property
    def series(self) -> dict:
        """Series after dropping the leading ``cfg.discard_fraction`` (``step`` included)."""
        ser = self.handle.series()
        n = len(ser.get("step", []))
        cut = int(self.cfg.discard_fraction * n)
        return {k: np.asarray(v)[cut:] for k, v in ser.items()} if n - cut >= 2 else {}

    @cached_property
    def requested(self) -> tuple:
        """The observables the task's job asked for (task attribute ``observables``)."""
        obs = self.handle.attrs.get("observables", ())
        return (obs,) if isinstance(obs, str) else tuple(str(o) for o in obs)

    @cached_property
    def frame_steps(self):
        return self.handle.frame_steps()

    @cached_property
    def frame_names(self) -> tuple:
        return tuple(self.handle.contents()["frames"])

    def has(self, obs) -> bool:
        """Whether this task holds the raw data ``obs`` needs (frames: at least one lag pair)."""
        if any(s not in self.series for s in obs.series):
            return False
        if obs.on_request and obs.name not in self.requested:
            return False
        if obs.frames and (self.pairs is None or any(f not in self.frame_names for f in obs.frames)):
            return False
        return True

    @cached_property
    def pairs(self):
        """Frame pairs on the log lag grid of the config, or None without usable frames."""
        steps = self.frame_steps
        if steps is None or steps.size < 2:
            return None
        span = int(steps[-1] - steps[0])
        max_lag = max(int(self.cfg.max_lag_fraction * span), int(np.min(np.diff(steps))))
        p = thin_pairs(select_log_lags(pair_frames_by_lag(steps, max_lag=max_lag),
                                       self.cfg.lags_per_decade), self.cfg.max_pairs)
        return p if len(p) else None

    @cached_property
    def positions(self):
        return self.handle.frames(("positions",))["positions"]

    @cached_property
    def theta(self):
        return self.handle.frames(("theta",))["theta"]

    def release(self) -> None:
        """Drop the cached frames (the pipeline calls this before the next task is opened)."""
        for k in ("positions", "theta", "msd", "mss", "overlap_values"):
            self.__dict__.pop(k, None)

    # ---- shared intermediates -------------------------------------------------------------
    @cached_property
    def vicsek(self) -> dict:
        return vicsek_stats(self.series["phi"], self.N)

    @cached_property
    def msd(self) -> LagCurve:
        return msd_curve(self.positions, self.frame_steps, self.dt, pairs=self.pairs)

    @cached_property
    def mss(self) -> LagCurve:
        return mss_nn_curve(self.positions, self.frame_steps, self.dt, self.box, pairs=self.pairs)

    @cached_property
    def overlap_values(self):
        return overlap_pairs(self.positions, self.frame_steps, self.cfg.delta, self.box,
                             pairs=self.pairs, method=self.cfg.overlap_method)


def _est(value, err=math.nan, n_eff=math.nan, method="", dof=math.nan) -> Estimate:
    return Estimate(float(value), float(err), float(n_eff), method, float(dof))


def _series_mean(name):
    def compute(t: TaskData) -> dict:
        return {name: time_average(t.series[name])}
    compute.__doc__ = f"Time average of the {name!r} series (blocking error, n_eff)."
    return compute


q = _series_mean("q")
energy = _series_mean("energy")
speed = _series_mean("speed")
_msq = _series_mean("speed_sq")


def mean_square_speed(t: TaskData) -> dict:
    """⟨|v|²⟩ from the ``speed_sq`` series (μk of the J = 0 solid: theory.compare)."""
    return {"mean_square_speed": _msq(t)["speed_sq"]}


def phi(t: TaskData) -> dict:
    """⟨φ⟩ with its error from the autocorrelation time (:func:`analysis.stats.time_average`)."""
    e = time_average(t.series["phi"])
    t.extra["phi_tau_int_samples"] = e.n_eff and len(t.series["phi"]) / (2 * e.n_eff)
    return {"phi": e}


def chi_phi(t: TaskData) -> dict:
    """χ_φ = N var(φ) (key ``chi``) and var(φ) (``chi_noN``), block-jackknife errors."""
    v = t.vicsek
    n_eff = time_average(t.series["phi"]).n_eff
    return {"chi": _est(v["chi"], v["chi_err"], n_eff, "block jackknife", v["chi_dof"]),
            "chi_noN": _est(v["chi_noN"], v["chi_noN_err"], n_eff, "block jackknife", v["chi_dof"])}


def binder_phi(t: TaskData) -> dict:
    """⟨φ²⟩, ⟨φ⁴⟩ and U_φ with block-jackknife errors sized by the slowest of φ's fluctuations
    (:func:`analysis.moments.order_moments`)."""
    mo = order_moments(t.series["phi"], t.N)
    return {"phi2": mo["m2"], "phi4": mo["m4"], "binder_phi": mo["binder"]}


def polarisation(t: TaskData) -> dict:
    """⟨P⟩, ⟨P²⟩, ⟨P⁴⟩, χ_P and U_P of the polarisation series
    (:func:`analysis.moments.order_moments`)."""
    mo = order_moments(t.series["polarisation"], t.N)
    return dict(zip(("P", "P2", "P4", "chi_P", "binder_P"), (mo[k] for k in
                                                          ("mean", "m2", "m4", "chi", "binder"))))


def msd(t: TaskData) -> dict:
    """The MSD curve and its late-lag plateau (mean MSD over the last decade of lags; the J = 0
    solid's cage size, inverted to μk by theory.compare.mu_k_from_msd_plateau)."""
    c = t.msd
    late = c.t >= c.t[-1] / 10.0
    plateau = float(np.mean(c.value[late]))
    err = float(np.std(c.value[late], ddof=1) / math.sqrt(late.sum())) if late.sum() > 1 else math.nan
    return {"msd": c, "msd_plateau": _est(plateau, err, late.sum(), "late-lag mean")}


#: from this many origin blocks (dof = blocks − 1) on, D_self's origin jackknife is its error
MIN_JACKKNIFE_DOF = 7


def d_self(t: TaskData) -> dict:
    """D_self = slope/(4 D0) of the MSD on its last decade of lags (analysis.motion.d_self).

    Error: the jackknife over blocks of time origins
    (:func:`analysis.motion.d_self_origin_jackknife`) when it has ≥ 8 blocks, i.e. the run
    spans ≥ 8 times the longest lag: it then sees every fluctuation of the fitted MSD, and
    taking the larger of it and the 2-dof sub-window spread would overstate the error (the
    segment protocol: rms pull 0.35). With fewer blocks, the larger of the fit/sub-window error
    and the jackknife, as before. ``dof``: that error's degrees of freedom (n_blocks − 1, else
    the sub-window spread's n_sub − 1 or the fit's n_points − 2)."""
    ds = d_self_fit(t.msd, t.D0)
    t.extra["d_self_window"] = ds["window"]
    t.extra["d_self_ratio_last"] = ds["ratio_last"]
    jk, jk_dof = d_self_origin_jackknife(t.msd, t.D0, with_dof=True)
    if np.isfinite(jk) and jk_dof >= MIN_JACKKNIFE_DOF:
        return {"d_self": _est(ds["d_self"], jk, math.nan, "origin-block jackknife", jk_dof)}
    err = float(np.nanmax([ds["d_self_err"], jk])) if np.isfinite([ds["d_self_err"], jk]).any() else math.nan
    dof = jk_dof if np.isfinite(jk) and jk >= np.nan_to_num(ds["d_self_err"]) else (
        len(ds["sub"]) - 1 if ds["d_self_err"] == ds.get("d_self_sub_spread") else ds["n_points"] - 2)
    return {"d_self": _est(ds["d_self"], err, math.nan, "origin-block jackknife", dof)}


def mss_nn(t: TaskData) -> dict:
    """MSS_nn curve and the cage lifetime τ_cage, τ*_cage = τ_cage − a/v0 and 1/τ_cage."""
    m = t.mss
    tc = tau_cage(m.t, m.value, tau_free=t.cfg.a / t.v0)
    return {"mss_nn": m, "tau_cage": _est(tc["tau_cage"]),
            "tau_cage_star": _est(tc["tau_cage_star"]), "inv_tau_cage": _est(tc["inv_tau_cage"])}


def melting(t: TaskData) -> dict:
    """The neighbour-relative melting criterion D_nn and D_self's aging and fit-window checks
    (:mod:`analysis.melting`)."""
    nn = _melting.neighbour_diffusion(t.mss, t.D0)
    ag = _melting.aging_halves(t.positions, t.frame_steps, t.dt, t.D0, t.cfg.max_lag_fraction)
    ew = _melting.early_window(t.msd, t.D0)
    t.extra["d_self_early_window_range"] = ew["window"]
    return {"d_nn": _est(nn["d_nn"], nn["d_nn_err"], math.nan, "MSS_nn slope/(8 D0)"),
            "d_self_first_half": _est(*ag["first"], math.nan, "first half of the frames"),
            "d_self_second_half": _est(*ag["second"], math.nan, "second half of the frames"),
            "d_self_aging_z": _est(ag["z"], math.nan, math.nan, "(second - first)/error"),
            "d_self_early_window": _est(ew["d_self"], ew["d_self_err"], math.nan, "lags [t_max/100, t_max/10]")}


def overlap(t: TaskData) -> dict:
    """Self-overlap Q(t) (sem over pairs) and its relaxation time τ_Q."""
    pq, qv = t.overlap_values
    qc = LagCurve(pq.lags, pq.lags * t.dt, np.array([v.mean() for v in qv]),
                  np.array([v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else np.nan for v in qv]),
                  pq.n_pairs())
    tq = tau_q(qc.t, qc.value, t.cfg.t_star)
    t.extra["tau_Q_truncated"] = tq["truncated"]
    return {"Q": qc, "tau_Q": _est(tq["tau_Q"])}


def chi4(t: TaskData) -> dict:
    """χ4(t) of the overlap."""
    pq, qv = t.overlap_values
    return {"chi4": chi4_curve(qv, pq, t.N, t.dt)}


def displacement_map(t: TaskData) -> dict:
    """Displacement maps and C(x_par, x_perp) over the lag nearest to ``cfg.tau_alpha``."""
    lag_all = pair_frames_by_lag(t.frame_steps)
    if not len(lag_all):
        return {}
    lag = int(lag_all.lags[int(np.argmin(np.abs(lag_all.lags * t.dt - t.cfg.tau_alpha)))])
    r = correlation_parallel_perp(t.positions, t.frame_steps, lag, t.box, 1.0,
                                  pairs=thin_pairs(lag_all, t.cfg.max_maps))
    if not r["n_maps"]:
        return {}
    field, h, _ = time_averaged_map(t.positions, t.frame_steps, lag, t.box, 1.0, pairs=lag_all)
    return {"maps": dict(C_sum=r["C"] * r["n_maps"], n=r["n_maps"], x=r["x"], field=field, h=h,
                         tau=lag * t.dt)}


def msd_theta(t: TaskData) -> dict:
    """Mean-square angular displacement of the polarity."""
    return {"msd_theta": msd_theta_curve(t.theta, t.frame_steps, t.dt, pairs=t.pairs)}


def alpha2(t: TaskData) -> dict:
    """Non-Gaussian parameter α2 of the angular displacements."""
    return {"alpha2": alpha2_theta(t.theta, t.frame_steps, t.dt, pairs=t.pairs)}
