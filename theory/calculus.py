"""Exact integration of exponential polynomials, the only integrals the reduced models need.

The Green's-function solutions of the linear models are (double) integrals of sums of
``c * var**m * exp(alpha*var)``. sympy's general `integrate` handles them but spends seconds on
case analysis; this helper integrates term by term in closed form. It assumes every exponent
``alpha`` that is not identically zero is non-zero (generic parameters, e.g. mu*k != D_r; the
degenerate cases are limits of the generic result).

Internally exponentials are replaced by an inert function so that sympy's automatic rewriting
exp(-x) -> 1/exp(x) cannot put the integration variable into a denominator.
"""
from __future__ import annotations

import sympy as sp

_E = sp.Function("_E")


def _to_inert(expr: sp.Expr) -> sp.Expr:
    expr = expr.replace(sp.exp, _E)
    return expr.replace(lambda z: z.is_Pow and isinstance(z.base, _E),
                        lambda z: _E(z.exp * z.base.args[0]))


def _from_inert(expr: sp.Expr) -> sp.Expr:
    return expr.replace(_E, sp.exp)


def _split_term(term: sp.Expr, var: sp.Symbol):
    """Yield (coefficient, power m, rate alpha) with term = sum c * var**m * exp(alpha*var)."""
    alpha = sp.Integer(0)
    rest = sp.Integer(1)
    for factor in sp.Mul.make_args(term):
        if isinstance(factor, _E):
            arg = sp.expand(factor.args[0])
            rate = arg.coeff(var, 1)
            remainder = sp.expand(arg - rate * var)
            if remainder.has(var) or rate.has(var):
                raise ValueError(f"exponent not linear in {var}: {factor}")
            alpha += rate
            rest *= _E(remainder)
        else:
            rest *= factor
    if not rest.has(var):
        return [(rest, 0, alpha)]
    poly = sp.Poly(rest, var)
    return [(coeff, monom[0], alpha) for monom, coeff in zip(poly.monoms(), poly.coeffs())]


def _antiderivative(c, m: int, alpha, var):
    if sp.simplify(alpha) == 0:
        return c * var ** (m + 1) / (m + 1)
    # int x^m e^{a x} dx = e^{a x} sum_j (-1)^j m!/(m-j)! x^{m-j} / a^{j+1}
    total = sp.Integer(0)
    for j in range(m + 1):
        total += (-1) ** j * sp.factorial(m) / sp.factorial(m - j) * var ** (m - j) / alpha ** (j + 1)
    return c * _E(alpha * var) * total


def integrate_exp(expr: sp.Expr, var: sp.Symbol, lower, upper) -> sp.Expr:
    """Definite integral of an exponential polynomial in `var` from lower to upper. upper may be
    sp.oo when every exponent rate is provably negative (positive symbols)."""
    inert = sp.expand(_to_inert(expr))
    result = sp.Integer(0)
    for term in sp.Add.make_args(inert):
        for c, m, alpha in _split_term(term, var):
            F = _antiderivative(c, m, alpha, var)
            if upper is sp.oo:
                if not (-alpha).is_positive:
                    raise ValueError(f"integral to infinity not provably convergent: {term}")
                hi = sp.Integer(0)
            else:
                hi = F.subs(var, upper)
            result += hi - F.subs(var, lower)
    return _from_inert(result)


def tidy(expr: sp.Expr) -> sp.Expr:
    """Compact canonical form: a sum over distinct exponentials, each with a factored coefficient."""
    expr = sp.expand(sp.powsimp(sp.expand(expr), combine="exp"))
    exps = sorted(expr.atoms(sp.exp), key=sp.default_sort_key)
    return sp.collect(expr, exps, func=sp.factor)


def long_time_limit(expr: sp.Expr, var: sp.Symbol, fallback: bool = True) -> sp.Expr:
    """var -> oo of a combination of decaying exponentials: every exp whose rate in `var` is
    provably negative is dropped; anything still depending on var goes to sympy's limit
    (or, with fallback=False, raises ValueError)."""
    inert = sp.expand(_to_inert(expr))

    def decays(e):
        rate = sp.expand(e.args[0]).coeff(var, 1)
        return rate != 0 and bool((-rate).is_positive)

    reduced = inert.replace(lambda e: isinstance(e, _E) and decays(e), lambda e: sp.Integer(0))
    reduced = sp.factor(sp.cancel(sp.together(_from_inert(reduced))))
    if reduced.has(var):
        if not fallback:
            raise ValueError("long-time limit not decidable by dropping decaying exponentials")
        return sp.factor(sp.limit(reduced, var, sp.oo))
    return reduced


def lyapunov(A: sp.Matrix, Q: sp.Matrix) -> sp.Matrix:
    """Symmetric 2x2 solution S of A S + S A^T + Q = 0 (stationary covariance of dX = AX dt + B dW
    with Q = B B^T), by solving the three linear equations for S_11, S_12, S_22."""
    s11, s12, s22 = sp.symbols("s_11 s_12 s_22")
    Sig = sp.Matrix([[s11, s12], [s12, s22]])
    eqs = A * Sig + Sig * A.T + Q
    sol = sp.solve([eqs[0, 0], eqs[0, 1], eqs[1, 1]], [s11, s12, s22], dict=True)[0]
    return Sig.subs(sol).applyfunc(sp.factor)
