"""Model parameters of the polar SPV model (Giavazzi et al. 2018, Model and Methods).

Units: length √A0, time 1/(μ K_A A0). The paper's defaults are K_P/(K_A A0) = 1,
v0 = μ f0 = 1 and D_r = 0.5; the free parameters are the alignment rate J and the
target shape index p0 = P0/√A0.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

#: stability limits of explicit stepping on the tissue forces, measured with the stability
#: suite (docs/STABILITY.md): beyond μ K_A A0 dt or μ K_P dt of these the energy rises step
#: after step, so ``Tissue.advance`` and the job-spec validation refuse such a dt up front
STIFFNESS_LIMITS = {"KA": 0.35, "KP": 0.1}


def stiffness_numbers(mu: float, KA: float, KP: float, A0: float, dt: float) -> dict:
    """μ K_A A0 dt and μ K_P dt, the products that :data:`STIFFNESS_LIMITS` bound."""
    return {"KA": mu * KA * A0 * dt, "KP": mu * KP * dt}


def stiffness_problem(mu: float, KA: float, KP: float, A0: float, dt: float) -> str | None:
    """A message naming the products beyond the limits and the largest dt allowed, or None."""
    stiff = stiffness_numbers(mu, KA, KP, A0, dt)
    over = {k: v for k, v in stiff.items() if v > STIFFNESS_LIMITS[k]}
    if not over:
        return None
    dt_max = min(STIFFNESS_LIMITS[k] * dt / v for k, v in stiff.items() if v > 0)
    names = {"KA": "μ K_A A0 dt", "KP": "μ K_P dt"}
    what = " and ".join(f"{names[k]} = {v:.3g} > {STIFFNESS_LIMITS[k]}" for k, v in over.items())
    return (f"dt = {dt:g} is too large for the stiffness: {what} (explicit stepping is unstable "
            f"there and the energy would rise step after step); use dt <= {dt_max:.3g}")


@dataclass(frozen=True)
class ModelParams:
    """Parameters of Eqs. (1)-(3) of the paper.

    E = Σ_i K_A (A_i − A0)² + K_P (P_i − P0)²  (Eq. 1, no factor ½), P0 = p0 √A0,
    ∂t r_i = μ (f0 n_i + F_i) with v0 = μ f0  (Eq. 2),
    ∂t θ_i = −J sin(θ_i − φ_i) + η_i, ⟨η_i(t) η_j(s)⟩ = 2 D_r δ_ij δ(t − s)  (Eq. 3).

    Attributes
    ----------
    p0 : target shape index P0/√A0 (dimensionless), > 0.
    J : alignment rate (1/time), ≥ 0.
    v0 : self-propulsion speed μ f0 (length/time), ≥ 0.
    Dr : rotational diffusion constant (1/time), ≥ 0.
    KA, KP : area and perimeter stiffness, ≥ 0. Negative stiffness is refused; zero is
        allowed on purpose: K_A = K_P = 0 is the free active Brownian particle limit used
        to validate the dynamics.
    A0 : target area, > 0.
    mu : mobility, > 0.
    """

    p0: float
    J: float = 0.0
    v0: float = 1.0
    Dr: float = 0.5
    KA: float = 1.0
    KP: float = 1.0
    A0: float = 1.0
    mu: float = 1.0

    def __post_init__(self):
        for name in ("p0", "J", "v0", "Dr", "KA", "KP", "A0", "mu"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"ModelParams.{name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"ModelParams.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        positive = ("p0", "A0", "mu")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"ModelParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("J", "v0", "Dr", "KA", "KP"):
            if getattr(self, name) < 0:
                raise ValueError(f"ModelParams.{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def P0(self) -> float:
        """Target perimeter P0 = p0 √A0."""
        return self.p0 * math.sqrt(self.A0)

    def as_dict(self) -> dict:
        return asdict(self)
