"""The `Result` record: one named, derived closed-form result and its verdict against the paper.

A `Result` carries the derived sympy expression, the model and assumptions it comes from, the
paper's printed form (as a sympy expression, transcribed symbol by symbol from the printed
equation, never used to derive anything) and a `Verdict` computed by sympy: the printed form
agrees when ``simplify(printed - derived) == 0``; otherwise the ratio printed/derived is simplified
and reported as the factor by which they differ. A ratio that still depends on the time variable
is a difference of functional form, not a factor.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Callable, Mapping

import sympy as sp

from spvmpi.theory import symbols as S


@dataclasses.dataclass(frozen=True)
class Verdict:
    """Outcome of comparing a printed formula with the derived one.

    status: "agrees", "differs by factor", "differs in form" or "not comparable".
    factor: printed / derived (simplified) when the printed form differs.
    under: for each named condition (e.g. "vbar = v_0", "d = 1"), the verdict re-computed after
        substituting it into both expressions, as (label, status, factor-or-None).
    """

    status: str
    factor: sp.Expr | None = None
    under: tuple[tuple[str, str, sp.Expr | None], ...] = ()
    detail: str = ""

    @property
    def agrees(self) -> bool:
        return self.status == "agrees"

    def agrees_under(self, label: str) -> bool:
        return any(lab == label and status == "agrees" for lab, status, _ in self.under)

    def text(self) -> str:
        if self.status == "not comparable":
            return "not comparable" + (f" ({self.detail})" if self.detail else "")
        msg = self.status
        if self.factor is not None:
            msg += f" (printed/derived = {sp.sstr(self.factor)})"
        if self.detail:
            msg += f" [{self.detail}]"
        for label, status, factor in self.under:
            msg += f"; with {label}: {status}"
            if factor is not None:
                msg += f" (printed/derived = {sp.sstr(factor)})"
        return msg


def _probe_points(exprs, variable, count=3, seed=12345):
    """Random positive parameter values (integers >= 3 for integer symbols) shared by exprs;
    for the time variable two different values, so that t-dependence can be detected."""
    import random
    rnd = random.Random(seed)
    free = set().union(*(e.free_symbols for e in exprs))
    pts = []
    for _ in range(count):
        base = {}
        for s in sorted(free, key=sp.default_sort_key):
            if s == variable:
                continue
            base[s] = sp.Integer(rnd.randint(3, 9)) if s.is_integer else \
                sp.Rational(rnd.randint(30, 300), 100)
        pts.append(base)
    return pts


def _num(expr, point):
    return complex(sp.N(expr.subs(point), 30))


def _numerically_zero(expr, variable) -> bool:
    """False when expr is certainly non-zero at some random point (cheap, no simplification)."""
    for pt in _probe_points([expr], variable):
        for tv in (sp.Rational(7, 10), sp.Rational(19, 10)):
            full = dict(pt)
            if variable is not None:
                full[variable] = tv
            try:
                val = _num(expr, full)
            except (TypeError, ValueError, ZeroDivisionError):
                return True  # undecidable numerically: let sympy decide
            if abs(val) > 1e-12:
                return False
    return True


def _is_zero(expr: sp.Expr, variable=None) -> bool:
    if not _numerically_zero(expr, variable):
        return False
    expr = sp.simplify(sp.powsimp(sp.expand(expr), combine="exp"))
    return expr == 0


def _depends_on(expr: sp.Expr, variable) -> bool:
    """Does expr vary with `variable`? Decided numerically at random parameter points."""
    if variable is None or not expr.has(variable):
        return False
    for pt in _probe_points([expr], variable):
        try:
            a = _num(expr, {**pt, variable: sp.Rational(7, 10)})
            b = _num(expr, {**pt, variable: sp.Rational(19, 10)})
        except (TypeError, ValueError, ZeroDivisionError):
            continue
        if abs(a - b) > 1e-9 * max(1.0, abs(a)):
            return True
    return False


def _single(derived, printed, variable):
    if _is_zero(printed - derived, variable):
        return "agrees", None
    ratio = printed / derived
    if _depends_on(ratio, variable):
        return "differs in form", None
    ratio = sp.factor(sp.simplify(sp.powsimp(sp.simplify(ratio), combine="exp")))
    if variable is not None:
        ratio = sp.factor(sp.simplify(ratio.subs(variable, 1)))
    return "differs by factor", ratio


def _long_time_ratio(derived, printed, variable):
    """printed/derived as t -> oo when both limits are decidable, else None."""
    from spvmpi.theory.calculus import long_time_limit
    try:
        lp = long_time_limit(printed, variable, fallback=False)
        ld = long_time_limit(derived, variable, fallback=False)
    except (ValueError, NotImplementedError):
        return None
    if ld == 0:
        return None
    return sp.factor(sp.simplify(lp / ld))


def compare(derived: sp.Expr, printed: sp.Expr | None, variable: sp.Symbol | None = None,
            conditions: Mapping[str, Mapping[sp.Symbol, sp.Expr]] | None = None,
            offset: sp.Expr | None = None) -> Verdict:
    """Compare a printed expression with a derived one by sympy simplification.

    variable: the independent variable (usually time t); a ratio printed/derived that depends on
        it means the printed form has the wrong functional form, not just a wrong prefactor.
    conditions: named substitutions ({"vbar = v_0": {vbar: v0}}) under which the comparison is
        repeated (only reported when the general verdict is not "agrees").
    offset: compare printed - offset with derived - offset (e.g. offset p0* for a line
        p_c = p0* - shift, so that the factor refers to the shift); agreement is unaffected.
    """
    if printed is None:
        return Verdict("not comparable", detail="no printed form")
    if offset is not None:
        v = compare(sp.expand(derived - offset), sp.expand(printed - offset), variable, conditions)
        return dataclasses.replace(v, detail=(v.detail + "; " if v.detail else "")
                                   + f"factors refer to (expression - {sp.sstr(offset)})"
                                   ) if v.status != "agrees" else v
    status, factor = _single(derived, printed, variable)
    if status == "agrees":
        return Verdict("agrees")
    under = []
    for label, subs in (conditions or {}).items():
        st, fa = _single(derived.subs(subs), printed.subs(subs), variable)
        under.append((label, st, fa))
    detail = ""
    if status == "differs in form":
        detail = f"ratio depends on {variable}"
        asym = _long_time_ratio(derived, printed, variable)
        if asym is not None:
            detail += f"; ratio -> {sp.sstr(asym)} as {variable} -> oo"
    return Verdict(status, factor=factor, under=tuple(under), detail=detail)


@dataclasses.dataclass(frozen=True)
class Printed:
    """A formula as printed in the paper (or a reference value of the project notes).

    ref: where it is printed, e.g. "SI, tethered MSD(t)".
    expr: the printed expression transcribed into the package's symbols.
    conditions: named substitutions under which to re-check it when it differs
        (e.g. {"d = 1": {d: 1}}).
    offset: optional expression subtracted from both before computing the factor (see compare).
    """

    ref: str
    expr: sp.Expr
    conditions: Mapping[str, Mapping[sp.Symbol, sp.Expr]] = dataclasses.field(default_factory=dict)
    offset: sp.Expr | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Result:
    """A named derived result (constructed with keyword fields only).

    name: registry key, e.g. "tethered.variance".
    title: one-line description.
    expr: the derived sympy expression (computed by the derivation function, never typed in).
    model: the stochastic model it comes from.
    assumptions: statements (stationary or transient, initial state, linearisation, conventions).
    printed: printed forms to compare with (possibly several, e.g. main text and SI).
    variable: the independent variable for the verdict (t for time dependences), or None.
    defaults: default numeric values of symbols for `numeric` (paper values and conventions).
    note: free text (e.g. why a comparison is by construction).
    status: derivation status: "derived" (sympy, from the stated model), "postulate (restated,
        not derived)", or "numerical" (a closed form that needs a numerical root or sum).
    domain: an expression that must be > 0 for the result to hold (e.g. the flock's stability
        margin); `numeric` raises ValueError where it is <= 0 instead of returning a number
        (a negative "variance" of an unstable linear model).
    checks: the independent checks of this result, as "module.function" (symbolic residuals,
        limits) or "tests/...py" (numerical checks against a simulation).
    """

    name: str
    title: str
    expr: sp.Expr
    model: str
    assumptions: tuple[str, ...] = ()
    printed: tuple[Printed, ...] = ()
    variable: sp.Symbol | None = None
    defaults: Mapping[sp.Symbol, float] = dataclasses.field(default_factory=dict)
    note: str = ""
    status: str = "derived"
    domain: sp.Expr | None = None
    checks: tuple[str, ...] = ()

    @functools.cached_property
    def verdicts(self) -> tuple[Verdict, ...]:
        """One verdict per printed form, computed by sympy."""
        return tuple(compare(self.expr, p.expr, self.variable, p.conditions, p.offset)
                     for p in self.printed)

    @property
    def verdict(self) -> Verdict:
        """The verdict against the first printed form (or "not comparable")."""
        return self.verdicts[0] if self.printed else Verdict("not comparable", detail="no printed form")

    @property
    def arguments(self) -> tuple[sp.Symbol, ...]:
        """Free symbols of the expression in a stable order (by their Python names)."""
        return tuple(sorted(self.expr.free_symbols, key=lambda s: S.PY_NAMES.get(s, s.name)))

    @property
    def argument_names(self) -> tuple[str, ...]:
        return tuple(S.PY_NAMES.get(s, s.name) for s in self.arguments)

    @functools.cached_property
    def _lambdified(self) -> Callable:
        return sp.lambdify(self.arguments, self.expr, modules=["numpy", "scipy"])

    @functools.cached_property
    def _lambdified_complex(self) -> Callable:
        import numpy as np
        return sp.lambdify(self.arguments, self.expr,
                           modules=[{"sqrt": np.emath.sqrt}, "numpy"])

    def numeric(self, complex_values: bool = False, **values):
        """Evaluate with numpy (arrays broadcast). Keyword names are those of `argument_names`
        (v0, Dr, mu, k, J, vbar, t, d, kappa, p0, p0_star, dt, tau_cage, a, n); missing ones fall
        back to `defaults`. complex_values=True evaluates square roots of negative numbers as
        complex (e.g. underdamped roots) and returns the real part."""
        unknown = set(values) - set(self.argument_names)
        if unknown:
            raise TypeError(f"{self.name}: unknown arguments {sorted(unknown)}")
        args = []
        for sym, name in zip(self.arguments, self.argument_names):
            if name in values:
                args.append(values[name])
            elif sym in self.defaults:
                args.append(self.defaults[sym])
            else:
                raise TypeError(f"{self.name}: missing value for {name!r}")
        self._check_domain(values)
        if complex_values:
            import numpy as np
            return np.real(self._lambdified_complex(*args))
        return self._lambdified(*args)

    def _check_domain(self, values):
        if self.domain is None:
            return
        import numpy as np
        syms = sorted(self.domain.free_symbols, key=lambda s: S.PY_NAMES.get(s, s.name))
        args = []
        for s_ in syms:
            name = S.PY_NAMES.get(s_, s_.name)
            args.append(values[name] if name in values else self.defaults.get(s_, np.nan))
        margin = np.asarray(sp.lambdify(syms, self.domain, "numpy")(*args), dtype=float)
        if np.any(~(margin > 0)):
            raise ValueError(f"{self.name}: outside its domain {sp.sstr(self.domain)} > 0 "
                             f"(got {np.min(margin):.4g}); the linear model has no stationary "
                             "state there, so no variance is returned")

    def latex(self) -> str:
        return sp.latex(self.expr)
