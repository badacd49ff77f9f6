"""Shared sympy symbols of the theory package.

Units (Giavazzi et al. 2018, "Model and Methods"): length sqrt(A0), time 1/(mu K_A A0).
Every symbol is declared positive where the physics requires it, which lets sympy simplify
square roots and exponentials without case splits.

Symbols
-------
t      time since the start of the measurement (or lag time), [1/(mu K_A A0)]
v0     self-propulsion speed mu f0, [sqrt(A0) mu K_A A0]
Dr     rotational diffusion rate, [mu K_A A0]
mu     mobility
k      cage (tether) spring constant; mu*k is the cage relaxation rate
J      alignment rate of the polarity on the velocity direction, eq. (angle)
vbar   mean speed of a flock (SI "Mean square displacement in the solid phases")
p0, p0s  target shape index and its critical value p0* (v0 = 0 rigidity transition)
kappa  proportionality constant in Delta E = kappa (p0* - p0) (the paper takes 1)
d      convention: number of degrees of freedom used when a variance is mapped to a
       temperature, k <dr^2> = d k_B T, and a diffusivity to a temperature, MSD = 2 d mu k_B T t.
       Equipartition in 2D is d = 2; d = 1 reproduces the paper's printed forms.
h      Euler time step dt
tau_cage, tau_free, a_size  cage lifetime, free-flight time, cell size (main text,
       "Flocking requires slow structural rearrangements")
n      number of sides of a regular polygon
"""
import sympy as sp

t = sp.Symbol("t", nonnegative=True)
v0 = sp.Symbol("v_0", positive=True)
Dr = sp.Symbol("D_r", positive=True)
mu = sp.Symbol("mu", positive=True)
k = sp.Symbol("k", positive=True)
J = sp.Symbol("J", positive=True)
vbar = sp.Symbol("vbar", positive=True)
p0 = sp.Symbol("p_0", positive=True)
p0s = sp.Symbol("p_0^*", positive=True)
kappa = sp.Symbol("kappa", positive=True)
d = sp.Symbol("d", positive=True)
h = sp.Symbol("h", positive=True)
tau_cage = sp.Symbol("tau_cage", positive=True)
tau_free = sp.Symbol("tau_free", positive=True)
a_size = sp.Symbol("a", positive=True)
n = sp.Symbol("n", positive=True, integer=True)
kT = sp.Symbol("k_B T", positive=True)  # thermal energy of a passive reference particle
lam_ou = sp.Symbol("lambda", positive=True)  # OU relaxation rate (theory.euler)
D_ou = sp.Symbol("D", positive=True)  # OU diffusion constant (theory.euler)
# Dummy integration variables.
s1 = sp.Symbol("s_1", nonnegative=True)
s2 = sp.Symbol("s_2", nonnegative=True)
u = sp.Symbol("u", nonnegative=True)

#: Paper parameter values (units above): v0 = mu f0 = 1, Dr = 0.5, mu = 1, p0* = 3.81,
#: kappa = 1, paper convention d = 1.
PAPER_VALUES = {v0: 1.0, Dr: 0.5, mu: 1.0, p0s: 3.81, kappa: 1.0, d: 1.0}

#: Name under which each symbol is passed to the lambdified numeric functions.
PY_NAMES = {
    t: "t", v0: "v0", Dr: "Dr", mu: "mu", k: "k", J: "J", vbar: "vbar", p0: "p0",
    p0s: "p0_star", kappa: "kappa", d: "d", h: "dt", tau_cage: "tau_cage",
    tau_free: "tau_free", a_size: "a", n: "n", lam_ou: "lam", D_ou: "D", kT: "kT",
}
