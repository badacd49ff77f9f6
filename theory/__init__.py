"""Closed-form theory of the polar SPV model, derived with sympy (see theory.results).

Modules: symbols, calculus, result (Result/Verdict), abp, tethered, flocking, temperature,
transitions, polygon, euler (exact Euler-scheme moments), results (registry), sde (Euler-Maruyama
integrators), validation (simulation vs theory), compare (fits against SPV data), render, report,
docs (generates docs/THEORY.md).
"""


def cli_main(argv=None) -> int:
    """Entry point for `spvmpi theory [--format markdown|json|latex]` (delegated from spvmpi.cli)."""
    from spvmpi.theory.render import main
    return main(argv)


__all__ = ["cli_main"]
