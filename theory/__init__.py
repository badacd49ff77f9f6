"""Closed-form theory of the polar SPV model, derived with sympy (see theory.results)."""
