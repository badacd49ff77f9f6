"""The cage beyond the variance (theory.cage): the closed moment hierarchy to order 4, re-derived
and substituted back, an independent lab-frame recursion, the limits, and the closed forms
(any change of a sign or factor in the generator or the recursion breaks them)."""
import sympy as sp

from spvmpi.theory import cage, results, tethered
from spvmpi.theory import symbols as S

g, Dr, v0 = S.mu * S.k, S.Dr, S.v0


def test_hierarchy_substituted_back_and_independent_recursion():
    bad = {k: v for k, v in cage.moment_residuals().items() if v != 0}
    assert not bad, bad


def test_limits():
    bad = {k: v for k, v in cage.limit_checks().items() if v != 0}
    assert not bad, bad


def test_closed_forms():
    # <r^4> from the complex recursion by hand: M(1,0) = v0/(g+Dr), M(1,1) = v0^2/(g(g+Dr)),
    # M(2,0) = 2 v0 M(1,0)/(2g+4Dr), M(2,1) = v0(2 M(1,1) + M(2,0))/(3g+Dr),
    # M(2,2) = 2 v0 (M(1,2) + M(2,1))/(4g), M(1,2) = M(2,1) (complex conjugates, real here)
    m10 = v0 / (g + Dr)
    m11 = v0**2 / (g * (g + Dr))
    m20 = 2 * v0 * m10 / (2 * g + 4 * Dr)
    m21 = v0 * (2 * m11 + m20) / (3 * g + Dr)
    m22 = 4 * v0 * m21 / (4 * g)
    assert sp.simplify(cage.fourth_moment() - m22) == 0
    assert sp.simplify(cage.second_moment() - tethered.variance()) == 0
    a2 = -g * (7 * Dr + 3 * g) / (2 * (Dr + 3 * g) * (2 * Dr + g))
    assert sp.simplify(cage.alpha2() - a2) == 0
    assert sp.simplify(cage.displacement_alpha2_plateau() - a2 / 2) == 0


def test_alpha2_negative_everywhere_and_registered():
    f = sp.lambdify((S.k, S.Dr), cage.alpha2().subs(S.mu, 1))
    for kk in (0.01, 0.3, 1.0, 10.0, 1e3):
        for dr in (1e-3, 0.5, 5.0, 1e3):
            assert -0.5 <= f(kk, dr) < 0
    for name in ("cage.fourth_moment", "cage.alpha2", "cage.displacement_alpha2_plateau"):
        assert results.get(name).checks
