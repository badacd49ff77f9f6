"""``spvmpi accuracy``: weak error of the step schemes against dt and against wall time.

Modules: config (the sweep, the schemes read from spvmpi.engine.schemes.SCHEMES, expected
orders), exact (the exact references, from spvmpi.theory), reduced (A1, A2), spv (A3 and B, the
real engine on worker processes), fits, findings (statements computed from the run), figure,
report, command (``run`` and ``main``). The report goes to the current directory or ``--out``.

Units: length √A0, time 1/(μ K_A A0) (paper defaults v0 = 1, D_r = 0.5, K_P/(K_A A0) = 1).

Part A — cases with exact answers
    A1 *alignment relaxation* (deterministic, reduced model: one polarity with its velocity
       direction φ frozen, J > 0, D_r = 0): ∂t ψ = −J sin ψ, ψ = θ − φ, exact solution
       tan(ψ(t)/2) = tan(ψ0/2) e^{−J t}. The engine cannot freeze φ, so the reduced model is
       integrated with the engine's own step formulas: :func:`spvmpi.engine.kinematics.polarity_step`
       (``euler``: ψ −= J dt sin ψ; ``exact_align``: :func:`spvmpi.engine.kinematics._exact_relaxation`)
       and, for ``heun``, the engine's predictor (that same Euler update) and trapezoidal
       corrector written out with :func:`spvmpi.engine.kinematics.sin_misalignment`.
    A2 *tethered active particle* (reduced model, the SI's caging model): ∂t δr = v0 n − μk δr,
       ∂t θ = η. Started at δr = 0, its exact second moment is

           ⟨δr²⟩(t) = 2 v0²/(a − D_r) · [(1 − e^{−(a+D_r)t})/(a + D_r) − (1 − e^{−2at})/(2a)],
           a = μk,  →  v0²/(a(a + D_r))  for t → ∞ (the SI's stationary value).

       (Derivation: δr(t) = v0 ∫_0^t e^{−a(t−s)} n(s) ds and ⟨n(s)·n(s')⟩ = e^{−D_r|s−s'|}.)
       The SI's printed MSD(t) does *not* tend to its own printed limit (it tends to
       v0² D_r / (2a(a + D_r))); the expression above does. The engine cannot express a tether,
       so the reduced scheme is integrated by :func:`spvmpi.theory.sde.tethered_common_paths`
       with the engine's formulas: Euler δr += dt (v0 n(θ_k) − a δr),
       θ_{k+1} = θ_k + √(2 D_r dt) ξ_k (exact in law), and Heun's predictor/trapezoidal
       corrector with the same increment. The exact moments are the theory registry's
       ``tethered.msd_from_tether`` and ``tethered.variance``. At J = 0 ``exact_align`` *is*
       ``euler``. Common random numbers: every dt uses the same Brownian path θ(t) sampled on a
       fine grid, so differences between dts have a small variance.
    A3 *free active Brownian particle*, with the real engine (K_A = K_P = 0, so F = 0 and
       φ_i = θ_i: alignment cannot act). Exact MSD(t) = (2 v0²/D_r²)(D_r t − 1 + e^{−D_r t})
       (registry ``abp.msd``).
       The Euler scheme's own expectation is the midpoint-rule sum dt² Σ_jk e^{−D_r dt|j−k|}
       (weights ½ at both ends for Heun): its bias is O(dt²) and far below the statistical
       error; the engine must match both within error bars.

Part B — SPV observables (real engine, N = 64, paper parameters): a liquid (p0 = 3.8, J = 1)
and a flocking case (p0 = 3.8, J = 8). For every scheme and dt: the MSD at a fixed lag
(centre-of-mass frame, :func:`spvmpi.analysis.motion.msd`), the Vicsek order parameter φ, the shape index q and
D_self = [MSD(τ2) − MSD(τ1)] / (4 D0 (τ2 − τ1)), D0 = v0²/(2 D_r). Every replica starts all
(scheme, dt) runs from the same equilibrated state with the same seed (common random numbers).
The reference X0 (dt → 0) is a joint generalised Richardson fit X = X0 + b_s dt + c_s dt² with one
X0 shared by all schemes (weighted by the replica error bars); the bias X − X0 is reported with
its statistical error (replica scatter) kept apart from the uncertainty of X0.

The weak order p is the slope of log|error| against log dt over the points whose bias is
resolved (> 2σ); "dt for 1 %" solves C dt^p = 1 % of the reference on that power law (with one
resolved point: the expected order through it).
"""

from __future__ import annotations

from spvmpi.studies.accuracy.command import main, run
from spvmpi.studies.accuracy.config import (EXPECTED_ORDER, OBSERVABLES, ORDER_TOLERANCE, Config,
                                            expected_order, scheme_names)
from spvmpi.studies.accuracy.exact import (free_abp_msd, relaxation_exact, scheme_free_msd,
                                           si_printed_tethered_limit, tethered_moment,
                                           tethered_stationary)
from spvmpi.studies.accuracy.fits import (dt_for_tolerance, exact_case_orders, fit_order,
                                          richardson_joint, spv_dt_for_1pct)
from spvmpi.studies.accuracy.reduced import (j8_alignment_error, relaxation_path,
                                             stiff_alignment_demo, study_alignment, study_tethered)
from spvmpi.studies.accuracy.report import write_report
from spvmpi.studies.accuracy.spv import study_free, study_spv, warm_up

__all__ = [
    "Config", "EXPECTED_ORDER", "OBSERVABLES", "ORDER_TOLERANCE", "dt_for_tolerance",
    "exact_case_orders", "expected_order", "fit_order", "free_abp_msd", "j8_alignment_error",
    "main", "relaxation_exact", "relaxation_path", "richardson_joint", "run", "scheme_free_msd",
    "scheme_names", "si_printed_tethered_limit", "spv_dt_for_1pct", "stiff_alignment_demo",
    "study_alignment", "study_free", "study_spv", "study_tethered", "tethered_moment",
    "tethered_stationary", "warm_up", "write_report",
]
