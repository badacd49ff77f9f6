"""Shape index q = P/sqrt(A) of a regular n-gon (reference values for the SPV shape index,
main text "Model and Methods": q = <P_i/sqrt(A_i)>, solid-liquid criterion q = 3.813).

Derived from a regular n-gon of circumradius R: n isosceles triangles of apex angle 2 pi/n,
area A = (n/2) R^2 sin(2 pi/n), perimeter P = 2 n R sin(pi/n); R is fixed by A = 1.
"""
from __future__ import annotations

import sympy as sp

from spvmpi.theory import symbols as S

_R = sp.Symbol("R", positive=True)


def area(n=S.n) -> sp.Expr:
    return n / 2 * _R**2 * sp.sin(2 * sp.pi / n)


def perimeter(n=S.n) -> sp.Expr:
    return 2 * n * _R * sp.sin(sp.pi / n)


def shape_index(n=S.n) -> sp.Expr:
    """q = P/sqrt(A); scale invariant, so R cancels (equivalently: the unit-area polygon's P).
    q^2 = P^2/A is simplified with the double-angle identity to 4 n tan(pi/n)."""
    q2 = sp.cancel(perimeter(n)**2 / area(n))
    q2 = sp.simplify(sp.expand_trig(q2.subs(sp.sin(2 * sp.pi / n), 2 * sp.sin(sp.pi / n) * sp.cos(sp.pi / n))))
    q2 = sp.simplify(q2.rewrite(sp.tan)) if q2.has(sp.cos) else q2
    return sp.sqrt(sp.factor(q2))


def circle_limit() -> sp.Expr:
    """n -> oo: 2 sqrt(pi), the circle."""
    return sp.limit(shape_index(), S.n, sp.oo)


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory.result import Printed, Result
    return (
        Result(name="polygon.shape_index", title="shape index of the unit-area regular n-gon",
               expr=shape_index(), model="regular polygon geometry", assumptions=("unit area",),
               printed=(Printed("project notes: 2 sqrt(n tan(pi/n))",
                                2 * sp.sqrt(S.n * sp.tan(sp.pi / S.n))),),
               note="n = 4, 5, 6: " + ", ".join(
                   f"{float(shape_index().subs(S.n, m)):.4f}" for m in (4, 5, 6))
               + f"; n -> oo: 2 sqrt(pi) = {float(circle_limit()):.4f}"),
    )
