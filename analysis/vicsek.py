"""Vicsek order parameter phi and its susceptibility chi_phi from the engine's phi(t) series.

phi(t) = |sum_i v_i/|v_i|| / N per recorded step (docs/ARCHITECTURE.md). The paper defines
(Model and Methods) the mean phi = <phi(t)> and

* main text:  chi_phi = < (phi(t) - <phi>)^2 >            (``with_N=False``)
* SI (Finite-size effects and flocking transition):
              chi_phi = N < (phi(t) - <phi>)^2 >          (``with_N=True``)

Convention chosen here: the SI form **with the factor N is the primary one** (``chi``), because it
is the one used for the finite-size analysis and it makes peak heights comparable across N; the
main-text form is always reported too (``chi_noN``). Both are time variances within one
trajectory; the average over replicas is done afterwards (pipeline).

For N independent random orientations (no flocking), phi is the length of a 2-D random walk of N
unit steps divided by N: <phi> -> sqrt(pi/(4N)) and N Var(phi) -> 1 - pi/4 for large N
(Rayleigh limit; corrections O(1/N)).
"""

from __future__ import annotations

import numpy as np

from .stats import gamma_error, variance_error

__all__ = ["phi_random", "chi_random", "vicsek_stats", "chi_phi"]


def phi_random(n_cells) -> np.ndarray:
    """Expected phi for N random orientations, sqrt(pi/(4N)) (large-N limit)."""
    return np.sqrt(np.pi / (4.0 * np.asarray(n_cells, dtype=np.float64)))


def chi_random(with_N: bool = True, n_cells=None):
    """chi_phi for N random orientations: 1 - pi/4 with the factor N, (1 - pi/4)/N without."""
    c = 1.0 - np.pi / 4.0
    if with_N:
        return c
    if n_cells is None:
        raise ValueError("n_cells is required when with_N=False")
    return c / np.asarray(n_cells, dtype=np.float64)


def chi_phi(phi, n_cells: int, with_N: bool = True) -> float:
    """Susceptibility of one phi(t) series: [N] * mean((phi - mean(phi))^2) (see module doc)."""
    phi = np.asarray(phi, dtype=np.float64)
    v = float(np.mean((phi - phi.mean()) ** 2))
    return v * n_cells if with_N else v


def vicsek_stats(phi, n_cells: int, discard: int = 0) -> dict:
    """Mean phi and chi_phi (both conventions) of one series, with errors.

    Parameters
    ----------
    phi : float array (n_s,)
        phi(t) series (dimensionless), equally spaced samples.
    n_cells : int
        N.
    discard : int
        Number of leading samples to drop (extra equilibration).

    Returns
    -------
    dict with ``phi`` and ``phi_err`` (:func:`analysis.stats.gamma_error`), ``chi`` and
    ``chi_err`` (with N; :func:`analysis.stats.variance_error`, i.e. the Γ-method error of the
    mean of the fluctuations N(φ − ⟨φ⟩)², windowed on their own autocorrelation time
    ``tau_chi`` (samples), window ``chi_window``, ``chi_dof`` = n/(2W + 1) degrees of freedom),
    ``chi_noN`` and ``chi_noN_err`` (without N), ``tau_int`` (integrated autocorrelation time of
    phi in samples), ``n_samples``, ``phi_random`` = sqrt(pi/(4N)), ``converged`` (an error
    could be formed).
    """
    phi = np.asarray(phi, dtype=np.float64)[int(discard):]
    if phi.size < 2:
        raise ValueError("need at least two phi samples")
    b = gamma_error(phi)
    chi = chi_phi(phi, n_cells, True)
    g = variance_error(phi, n_cells)  # the Γ method on N(φ − ⟨φ⟩)² (Wolff 2004, sec. 3)
    chi_err = float(g["sem"])
    return dict(phi=b["mean"], phi_err=b["sem"], chi=chi, chi_err=chi_err,
                chi_noN=chi / n_cells, chi_noN_err=chi_err / n_cells, tau_int=b["tau_int"],
                n_samples=int(phi.size), chi_dof=float(g["dof"]), tau_chi=float(g["tau_int"]),
                chi_window=int(g["window"]), converged=bool(np.isfinite(b["sem"])),
                phi_random=float(phi_random(n_cells)))
