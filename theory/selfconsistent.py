"""The self-consistent flock: the nonlinear polarity dynamics of a caged cell in a flocking solid.

Model (the small-noise limit of which is the linearised flocking solid, theory.flocking; the same
equations as theory.sde.aligning_nonlinear). A cell sits in a cage translating at vbar e_x;
dr is its displacement from the moving cage centre, gamma = mu k:
    d(dr)/dt = v - vbar e_x,   v = v0 n(theta) - gamma dr,
    dtheta = -J sin(theta - phi_v) dt + sqrt(2 Dr) dW,   phi_v = arg(v)     (paper eq. 3).
Self-consistency: in a rigidly translating tissue the internal forces cancel, sum_i F_i = 0, so
the mean cage force vanishes, <dr> = 0; since <v> = vbar in any stationary state, this is
    vbar = v0 <cos theta>                                    (the flock's speed condition).
The stationary density P(dr, theta) solves the Fokker-Planck equation
    0 = -div_dr[(v - vbar e_x) P] - d_theta[-J sin(theta - phi_v) P] + Dr d_theta^2 P,
solved here numerically (no linearisation) by its upwind finite-volume discretisation on a grid
of (dx, dy, theta) (a Markov jump process whose stationary law converges to P as the grid is
refined; first-order in the spacing, estimated by comparing two grids): `stationary`.
`solve` finds the flocking root vbar of vbar - v0 <cos theta>_vbar (Brent).

Predictions: vbar/v0 = <cos theta> (polar order) and the Vicsek order parameter of the engine,
phi = <cos phi_v> (mean unit velocity along the flock), in the mean-field limit N -> oo.

Closed form in the stiff-cage limit gamma -> oo: v = vbar e_x exactly, so phi_v = 0 and
P(theta) is the von Mises density ~ exp((J/Dr) cos theta):
    vbar/v0 = I1(J/Dr)/I0(J/Dr) = 1 - Dr/(2J) + O((Dr/J)^2)       (stiff_limit_order).
A flock with vbar close to v0 therefore needs J >> Dr; at the paper's Dr = 0.5 and J ~ 1 the
self-consistent speed is well below v0. Inserted into the linearised theory, J (1 - v0/vbar)
-> -Dr/2 as J -> oo, so the stability margin is mu k - Dr/2 (not mu k) even deep in the flock and
the linear theory has no stationary state at all when mu k < Dr/2 + O(Dr^2/J).
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import sympy as sp

from spvmpi.theory import symbols as S

_kappa = sp.Symbol("kappa_J", positive=True)  # J/Dr


class NoFlockingSolution(ValueError):
    """Raised when no self-consistent flocking state (vbar > 0) exists at the given parameters."""


@dataclasses.dataclass(frozen=True)
class Grid:
    """Grid of the Fokker-Planck solution: n_xy cells per displacement axis, n_theta angles."""

    n_xy: int = 36
    n_theta: int = 48


def stiff_limit_order() -> sp.Expr:
    """vbar/v0 = <cos theta> = d/dkappa log Z of the von Mises density exp(kappa cos theta),
    kappa = J/Dr, with Z = int_0^2pi exp(kappa cos theta) dtheta = 2 pi I0(kappa)
    (the integral representation of I0, checked term by term in stiff_limit_checks)."""
    return sp.simplify(sp.diff(sp.log(2 * sp.pi * sp.besseli(0, _kappa)), _kappa)
                       .rewrite(sp.besseli))


def stiff_limit_checks(order: int = 8) -> dict[str, sp.Expr]:
    """Residuals (0): the Taylor coefficients of int_0^2pi exp(kappa cos theta) dtheta (term by
    term, int cos^n) equal those of 2 pi I0(kappa) to `order`."""
    th = sp.Symbol("theta", real=True)
    series_Z = sum(_kappa**m / sp.factorial(m) * sp.integrate(sp.cos(th)**m, (th, 0, 2 * sp.pi))
                   for m in range(order + 1))
    series_I0 = sp.series(2 * sp.pi * sp.besseli(0, _kappa), _kappa, 0, order + 1).removeO()
    return {"Z series - 2 pi I0 series": sp.expand(series_Z - series_I0)}


def _stiff_order_fn():
    from scipy.special import i0e, i1e
    return lambda kappa: i1e(kappa) / i0e(kappa)


def _drift(v0, Dr, mu_k, J, vbar, x, y, th):
    c, s = np.cos(th), np.sin(th)
    vx, vy = v0 * c - mu_k * x, v0 * s - mu_k * y
    speed = np.hypot(vx, vy)
    sin_d = np.where(speed > 0, (s * vx - c * vy) / np.where(speed > 0, speed, 1.0), 0.0)
    return vx - vbar, vy, -J * sin_d, vx, vy, speed


def _axes(v0, mu_k, vbar, grid):
    """Cell centres: dx in [-(v0 + vbar)/gamma, (v0 - vbar)/gamma], dy in [-v0/gamma, v0/gamma],
    the region the drift never leaves (convex hull of the fixed points (v0 n - vbar e_x)/gamma)."""
    lo_x, hi_x = -(v0 + vbar) / mu_k, (v0 - vbar) / mu_k
    hx, hy = (hi_x - lo_x) / grid.n_xy, 2 * v0 / mu_k / grid.n_xy
    x = lo_x + hx * (np.arange(grid.n_xy) + 0.5)
    y = -v0 / mu_k + hy * (np.arange(grid.n_xy) + 0.5)
    th = 2 * np.pi * np.arange(grid.n_theta) / grid.n_theta - np.pi
    return x, y, th, hx, hy, 2 * np.pi / grid.n_theta


def _stationary_law(rates, p0=None, tol=1e-10, max_iter=200000) -> np.ndarray:
    """Stationary law of the jump process with off-diagonal rate matrix `rates` (CSR), by power
    iteration of the uniformised chain p <- p (I + Q/Lambda), Lambda = 1.05 max exit rate, until
    the residual |p Q|_1 / Lambda < tol (checked every 200 iterations)."""
    out = np.asarray(rates.sum(axis=1)).ravel()
    lam = 1.05 * out.max()
    PT = (rates.T / lam).tocsr()
    stay = 1.0 - out / lam
    p = np.full(out.size, 1.0 / out.size) if p0 is None else p0.ravel().copy()
    for it in range(max_iter):
        p = stay * p + PT @ p
        if it % 200 == 199:
            res = np.abs(PT @ p - (out / lam) * p).sum()
            if res < tol:
                return p / p.sum()
    raise RuntimeError(f"Fokker-Planck power iteration did not converge (residual {res:.2g})")


def stationary(v0: float, Dr: float, mu_k: float, J: float, vbar: float,
               grid: Grid = Grid(), p0=None) -> dict:
    """Stationary law of the upwind discretisation at given vbar. Returns the averages
    cos_theta = <cos theta>, phi = <cos phi_v>, mean_x = <dx>, y2 = <dy^2>, theta2 = <theta^2>
    (theta in (-pi, pi]), and the density (n_xy, n_xy, n_theta)."""
    import scipy.sparse as sps
    x, y, th, hx, hy, ht = _axes(v0, mu_k, vbar, grid)
    X, Y, T = np.meshgrid(x, y, th, indexing="ij")
    bx, by, bt, vx, vy, speed = _drift(v0, Dr, mu_k, J, vbar, X, Y, T)
    nx, ny, nt = X.shape
    idx = np.arange(X.size).reshape(X.shape)
    rows, cols, rates = [], [], []

    def hop(rate, shift, axis, periodic):
        src = idx
        dst = np.roll(idx, -shift, axis=axis)
        ok = np.ones(X.shape, bool)
        if not periodic:  # no flux through the outer faces (the drift points inward there)
            edge = [slice(None)] * 3
            edge[axis] = -1 if shift > 0 else 0
            ok[tuple(edge)] = False
        keep = ok & (rate > 0)
        rows.append(src[keep])
        cols.append(dst[keep])
        rates.append(rate[keep])

    hop(np.maximum(bx, 0) / hx, 1, 0, False)
    hop(np.maximum(-bx, 0) / hx, -1, 0, False)
    hop(np.maximum(by, 0) / hy, 1, 1, False)
    hop(np.maximum(-by, 0) / hy, -1, 1, False)
    hop(Dr / ht**2 + np.maximum(bt, 0) / ht, 1, 2, True)
    hop(Dr / ht**2 + np.maximum(-bt, 0) / ht, -1, 2, True)
    r, c, q = (np.concatenate(a) for a in (rows, cols, rates))
    p = _stationary_law(sps.coo_matrix((q, (r, c)), shape=(X.size, X.size)).tocsr(), p0)
    p = p.reshape(X.shape)
    return {"cos_theta": float(np.sum(p * np.cos(T))),
            "phi": float(np.sum(p * np.where(speed > 0, vx / np.where(speed > 0, speed, 1), 0))),
            "mean_x": float(np.sum(p * X)), "y2": float(np.sum(p * Y**2)),
            "theta2": float(np.sum(p * T**2)), "density": p}


SCALARS = ("cos_theta", "phi", "mean_x", "y2", "theta2")


def averages(v0: float, Dr: float, mu_k: float, J: float, vbar: float,
             grid: Grid = Grid()) -> dict:
    """Stationary averages at given vbar, Richardson-extrapolated from `grid` and the grid of half
    its resolution (first-order scheme: 2 fine - coarse); "<name>_grid_error" is |fine - coarse|,
    a bound on the extrapolation error well above its actual size (checked against the SDE)."""
    coarse = Grid(grid.n_xy // 2, grid.n_theta // 2)
    a, b = stationary(v0, Dr, mu_k, J, vbar, grid), stationary(v0, Dr, mu_k, J, vbar, coarse)
    out = {}
    for key in SCALARS:
        out[key] = 2 * a[key] - b[key]
        out[key + "_grid_error"] = abs(a[key] - b[key])
    return out


@dataclasses.dataclass(frozen=True)
class Flock:
    """A self-consistent flocking state: vbar (flock speed), order = vbar/v0 = <cos theta>,
    phi = <cos phi_v> (Vicsek order parameter), y2 = <dy^2>, theta2 = <theta^2>, and the inputs."""

    vbar: float
    order: float
    phi: float
    y2: float
    theta2: float
    params: tuple
    grid_error: float = float("nan")


def solve(v0: float = 1.0, Dr: float = 0.5, mu_k: float = 1.0, J: float = 2.0,
          grid: Grid = Grid(24, 32), xtol: float = 1e-3) -> Flock:
    """The flocking root vbar in (0, v0) of f(vbar) = v0 <cos theta>_vbar - vbar (largest sign
    change from + to - on a scan of 13 speeds, then Brent); raises NoFlockingSolution when f < 0
    on the whole scan, i.e. only the disordered state vbar = 0 is self-consistent."""
    from scipy.optimize import brentq
    f = lambda vb: v0 * averages(v0, Dr, mu_k, J, vb, grid)["cos_theta"] - vb  # noqa: E731
    scan = np.linspace(0.02, 0.98, 13) * v0
    vals = [f(vb) for vb in scan]
    brackets = [i for i in range(len(scan) - 1) if vals[i] > 0 >= vals[i + 1]]
    if not brackets:
        raise NoFlockingSolution(
            f"no self-consistent flock at J = {J:g}, Dr = {Dr:g}, mu k = {mu_k:g}, v0 = {v0:g}: "
            f"v0 <cos theta> < vbar for every vbar in [{scan[0]:g}, {scan[-1]:g}] "
            "(only the disordered state vbar = 0)")
    i = brackets[-1]
    vb = brentq(f, scan[i], scan[i + 1], xtol=xtol)
    st = averages(v0, Dr, mu_k, J, vb, grid)
    return Flock(vb, vb / v0, st["phi"], st["y2"], st["theta2"], (v0, Dr, mu_k, J),
                 st["cos_theta_grid_error"])


def onset_slope(v0: float, Dr: float, mu_k: float, J: float, grid: Grid = Grid(24, 32),
                vbar: float = 0.02) -> float:
    """d(v0 <cos theta>)/d vbar at vbar -> 0 (finite difference at small vbar): the disordered
    state is unstable to flocking (a small flock speeds itself up) iff this exceeds 1."""
    return v0 * averages(v0, Dr, mu_k, J, vbar * v0, grid)["cos_theta"] / (vbar * v0)


def J_onset(v0: float = 1.0, Dr: float = 0.5, mu_k: float = 1.0, grid: Grid = Grid(24, 32),
            J_max: float = 50.0) -> float:
    """Mean-field flocking threshold of the caged cell: the J at which onset_slope = 1 (Brent);
    raises NoFlockingSolution if the slope stays below 1 up to J_max."""
    from scipy.optimize import brentq
    g = lambda J: onset_slope(v0, Dr, mu_k, J, grid) - 1.0  # noqa: E731
    lo, hi = 0.05, 1.0
    while g(hi) < 0:
        lo, hi = hi, 2 * hi
        if hi > J_max:
            raise NoFlockingSolution(f"onset slope < 1 for all J <= {J_max:g} at mu k = {mu_k:g}")
    return float(brentq(g, lo, hi, xtol=1e-3))


def stiff_order_in_J() -> sp.Expr:
    """vbar/v0 in the stiff-cage limit as a function of J and Dr."""
    return stiff_limit_order().subs(_kappa, S.J / S.Dr)


def deep_flock_margin() -> sp.Expr:
    """Stability margin mu k + J(1 - v0/vbar) of the linearised flock at the self-consistent
    vbar = v0 (1 - Dr/(2J) + O(J^-2)) (stiff-cage order), as J -> oo: mu k - Dr/2."""
    from spvmpi.theory import flocking
    vb = S.v0 * (1 - S.Dr / (2 * S.J))
    return sp.limit(sp.simplify(flocking.stability_margin().subs(S.vbar, vb)), S.J, sp.oo)


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Printed, Result
    model = ("nonlinear caged aligning cell: d(dr)/dt = v0 n - mu k dr - vbar e_x, "
             "dtheta = -J sin(theta - arg v) dt + sqrt(2 Dr) dW; vbar = v0 <cos theta>")
    checks = ("selfconsistent.stiff_limit_checks",
              "tests/unit/test_theory_selfconsistent.py (FP: von Mises limit, flux balance, root)",
              "tests/physics/test_theory_selfconsistent_sde.py (FP vs sde.aligning_nonlinear)")
    return (
        Result(name="selfconsistent.stiff_order", title="flock order vbar/v0 = <cos theta> for a "
               "stiff cage (mu k -> oo): I1(J/Dr)/I0(J/Dr)", expr=stiff_order_in_J(), model=model,
               assumptions=("stationary Fokker-Planck solution", "mu k -> oo: v = vbar e_x"),
               printed=(Printed("MT-solid and SI-MSD: vbar ~ v0 (deep in the flock)", S.v0 / S.v0),),
               defaults=P.DEFAULTS, checks=checks,
               note="The paper's vbar ~ v0 holds only for J >> Dr: 1 - vbar/v0 = Dr/(2J) + "
                    "O(J^-2); at finite mu k the order is lower still (FP solution), and at "
                    "Dr = 0.5, mu k <~ 1 no flocking root exists (spvmpi theory findings)."),
        Result(name="selfconsistent.deep_flock_margin",
               title="linear stability margin at the self-consistent vbar, J -> oo",
               expr=deep_flock_margin(), model=P.FLOCK_MODEL + "; vbar = v0 (1 - Dr/(2J))",
               assumptions=("stiff-cage self-consistent vbar", "J -> oo"),
               printed=(Printed("SI-MSD: margin mu k at vbar = v0", S.mu * S.k),),
               defaults=P.DEFAULTS, checks=("tests/unit/test_theory_selfconsistent.py",),
               note="Even deep in the flock the self-consistent speed lowers the margin by Dr/2; "
                    "T_eff^f is larger than printed by mu k/(mu k - Dr/2), and the linear flock "
                    "has no stationary state when mu k < Dr/2."),
    )
