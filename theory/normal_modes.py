"""Many-cell linear theory of the J = 0 active solid, with no fitted cage stiffness.

At a mechanical equilibrium R* of the SPV energy E (paper eq. 1), the equations of motion
(paper eq. 2) linearised in the displacements u = R - R* (2N components) are::

    du/dt = v0 N(t) - mu H u,      H = d^2 E / dR dR  (the Hessian, 2N x 2N),

with N = (cos theta_1, sin theta_1, ...) the polarities, theta_i independent rotational
diffusions at J = 0, so <N_a(t) N_b(s)> = (1/2) delta_ab exp(-Dr |t - s|) for the Cartesian
components. In the eigenbasis H e_n = lambda_n e_n the mode amplitudes a_n = e_n . u are
independent one-dimensional active Ornstein-Uhlenbeck processes with relaxation rate
gamma_n = mu lambda_n and a drive of intensity v0^2/2 and correlation time 1/Dr: each is one
Cartesian component of the tethered cell of theory.tethered with mu k -> mu lambda_n. So, per
cell, with the two translation modes (lambda = 0) removed (centre-of-mass frame)::

    <|u_i|^2>        = (1/N) sum_n (1/2) V(lambda_n),      V = theory.tethered.variance,
    MSD_cm(t)        = (1/N) sum_n (1/2) M(lambda_n, t),   M = theory.tethered.msd_stationary,
    MSD_cm(oo)       = 2 <|u_i|^2>,
    <|v_i|^2>_cm     = (1/N) sum_n (1/2) W(lambda_n),      W = theory.tethered.mean_square_speed,

and in the lab frame <|v_i|^2> adds v0^2/N (the free translation modes).
k_eff: the cage stiffness for which the single-cell picture (theory.tethered) has the same
stationary MSD plateau, i.e. the root of 2 V(k_eff) = MSD_cm(oo); no parameter is fitted.

This module is the theory only (sympy and numpy, no engine): `from_hessian` turns a Hessian
into the predictions. The engine side, spvmpi.studies.normal_modes, relaxes a tissue, builds
H by central differences of the analytic forces (Tissue.forces),
H[:, j] = -(F(R + h e_j) - F(R - h e_j)) / (2 h), with its asymmetry |H - H^T|/|H| and the
change between step h and 2h (truncation error O(h^2)), and simulates the same tissue.
Linear-response validity: the cells must stay in their cages (no T1 transitions) and
|u| must be small compared with the distance over which H changes; the mode sums are exact
for the linear model at any v0 (the variances scale as v0^2), so a deviation at v0 = 1 measures
the nonlinearity of the SPV energy. At J > 0 the alignment couples theta_i to the direction of
v_i; linearised about the isotropic state the torque -J sin(theta - phi_v) is not small
(phi_v is not close to theta), so the extension to small J is not tractable in this linear
framework (it is, about a flocking state: theory.flocking per mode, not done here).
Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np
import sympy as sp

from spvmpi.theory import symbols as S
from spvmpi.theory import tethered

@functools.lru_cache(maxsize=None)
def _mode_functions():
    """Per-mode (one Cartesian component) variance, stationary MSD and mean-square speed:
    half the 2D tethered-cell results with mu k -> mu lambda (theory.tethered)."""
    args = (S.k, S.v0, S.Dr, S.mu)
    var = sp.lambdify(args, tethered.variance() / 2, "numpy")
    speed = sp.lambdify(args, tethered.mean_square_speed() / 2, "numpy")
    msd = sp.lambdify((S.t,) + args, tethered.msd_stationary() / 2, "numpy")
    return var, msd, speed


@dataclasses.dataclass(frozen=True)
class Prediction:
    """Normal-mode predictions at J = 0 (units: length sqrt(A0), time 1/(mu K_A A0)).

    eigenvalues: all 2N Hessian eigenvalues, ascending (the first two are the translations);
    modes: the corresponding eigenvectors (columns); n_cells; v0, Dr, mu;
    variance: stationary <|u_i|^2> per cell (centre-of-mass frame); plateau: MSD_cm(oo);
    v2_cm, v2_lab: mean-square speed per cell; mu_k_eff: mu k of the single cell with the same
    plateau; hessian_accuracy: see spvmpi.studies.normal_modes.hessian; zero_modes: the two smallest |lambda| (should be ~0).
    """

    eigenvalues: np.ndarray
    modes: np.ndarray
    n_cells: int
    v0: float
    Dr: float
    mu: float
    variance: float
    plateau: float
    v2_cm: float
    v2_lab: float
    mu_k_eff: float
    hessian_accuracy: dict
    zero_modes: tuple

    @property
    def rates(self) -> np.ndarray:
        """Relaxation rates mu lambda_n of the 2N - 2 non-translation modes."""
        return self.mu * self.eigenvalues[2:]

    def msd(self, t) -> np.ndarray:
        """MSD_cm(t) per cell, the mode sum (1/N) sum_n (1/2) M(lambda_n, t); t array-like."""
        _, msd, _ = _mode_functions()
        t = np.atleast_1d(np.asarray(t, dtype=float))
        lam = self.eigenvalues[2:]
        return np.array([np.sum(msd(tt, lam, self.v0, self.Dr, self.mu)) for tt in t]) / self.n_cells


@functools.lru_cache(maxsize=None)
def _euler_variance():
    """Per-mode stationary variance of the Euler scheme with step dt (theory.euler, exact in dt)."""
    from spvmpi.theory import euler
    return sp.lambdify((S.k, S.v0, S.Dr, S.mu, S.h), euler.tethered_variance() / 2, "numpy")


def mode_sums(eigenvalues: np.ndarray, n_cells: int, v0: float, Dr: float, mu: float,
              dt: float | None = None) -> dict:
    """variance, plateau, v2_cm, v2_lab per cell from the non-translation eigenvalues; with dt,
    also "variance_euler"/"plateau_euler", the exact stationary values of the Euler scheme of
    step dt that the engine integrates (theory.euler per mode)."""
    var, _, speed = _mode_functions()
    lam = np.asarray(eigenvalues, dtype=float)
    v = float(np.sum(var(lam, v0, Dr, mu)) / n_cells)
    w = float(np.sum(speed(lam, v0, Dr, mu)) / n_cells)
    out = {"variance": v, "plateau": 2 * v, "v2_cm": w, "v2_lab": w + v0**2 / n_cells}
    if dt is not None:
        ve = float(np.sum(_euler_variance()(lam, v0, Dr, mu, dt)) / n_cells)
        out.update(variance_euler=ve, plateau_euler=2 * ve)
    return out


def mu_k_effective(plateau: float, v0: float, Dr: float, mu: float) -> float:
    """mu k of the single tethered cell whose stationary MSD plateau 2 v0^2/(mu k (mu k + Dr))
    equals `plateau` (positive root, solved in closed form)."""
    # 2 v0^2 / (g (g + Dr)) = P  ->  g^2 + Dr g - 2 v0^2/P = 0
    return float((-Dr + np.sqrt(Dr**2 + 8 * v0**2 / plateau)) / 2)


def from_hessian(H: np.ndarray, accuracy: dict, n_cells: int, v0: float, Dr: float,
                 mu: float) -> Prediction:
    """Normal-mode predictions from the Hessian H (2N x 2N, units K_A A0) of the SPV energy at
    a mechanical equilibrium (the study side, spvmpi.studies.normal_modes.hessian, builds it
    from the engine's forces; `accuracy` is its error report). Raises ValueError if H has a
    non-positive eigenvalue beyond the two translations (not a rigid solid)."""
    lam, vec = np.linalg.eigh(H)
    scale = float(np.max(np.abs(lam)))
    if lam[2] <= 1e-8 * scale:
        raise ValueError(f"Hessian has a third non-positive eigenvalue {lam[2]:.3g}: not a "
                         "rigid solid (a floppy or unstable mode besides the translations)")
    sums = mode_sums(lam[2:], n_cells, v0, Dr, mu)
    return Prediction(lam, vec, n_cells, v0, Dr, mu, sums["variance"], sums["plateau"],
                      sums["v2_cm"], sums["v2_lab"], mu_k_effective(sums["plateau"], v0, Dr, mu),
                      accuracy, (float(lam[0]), float(lam[1])))


_lam = sp.Symbol("lambda_n", positive=True)  # one Hessian eigenvalue
_P = sp.Symbol("P", positive=True)  # MSD plateau


def mode_variance() -> sp.Expr:
    """<a_n^2> of one mode: half the tethered variance at mu k -> mu lambda_n."""
    return sp.factor((tethered.variance() / 2).subs(S.k, _lam))


def mode_msd() -> sp.Expr:
    """<[a_n(t) - a_n(0)]^2> of one mode."""
    return sp.simplify((tethered.msd_stationary() / 2).subs(S.k, _lam))


def k_eff_expr() -> sp.Expr:
    """mu k_eff as a function of the plateau P: positive root of 2 v0^2/(g (g + Dr)) = P."""
    g = sp.Symbol("g", positive=True)
    roots = sp.solve(sp.Eq(tethered.msd_stationary_plateau().subs(S.k, g / S.mu), _P), g)
    return sp.simplify(roots[0])


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Result
    model = ("linearised SPV dynamics at a relaxed solid: du/dt = v0 N - mu H u, J = 0, "
             "H the Hessian of the SPV energy (paper eqs. 1-2)")
    checks = ("tests/unit/test_theory_normal_modes.py (mode sums = Lyapunov of the linear model; "
              "Hessian vs force response)",
              "docs/theory_data/normal_modes.json (SPV simulations, N = 100, 400)")
    common = dict(model=model, defaults=P.DEFAULTS, checks=checks,
                  assumptions=("stationary state", "linear response about the relaxed state",
                               "J = 0", "per mode: one Cartesian component of the tethered cell"))
    return (
        Result(name="normal_modes.mode_variance", title="stationary <a_n^2> of a normal mode "
               "(per-cell variance = (1/N) sum over the 2N - 2 non-translation modes)",
               expr=mode_variance(), **common),
        Result(name="normal_modes.mode_msd", title="stationary MSD of one mode (MSD_cm(t) = "
               "(1/N) sum_n)", expr=mode_msd(), variable=S.t, **common),
        Result(name="normal_modes.mu_k_eff", title="mu k_eff of the single-cell picture with the "
               "same MSD plateau P (no fit)", expr=k_eff_expr(), **common,
               note="Computed from the spectrum of each relaxed configuration; compared with "
                    "the k fitted to p_c(J) in docs/THEORY.md."),
    )
