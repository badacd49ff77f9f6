"""Closed-form theory of the polar SPV model, derived with sympy (see theory.results).

Modules: symbols, calculus, result (Result/Verdict), abp, tethered, flocking, temperature,
transitions, polygon, euler (exact Euler-scheme moments), cage, selfconsistent, normal_modes
(from a Hessian; the engine side is spvmpi.studies.normal_modes), printed (the paper's printed
forms), findings, results (registry), sde (Euler-Maruyama integrators), validation (simulation
vs theory), compare (fits against SPV data), predictions (the predictions table), render, docs
(generates docs/THEORY.md). sympy and numpy only: the theory imports no engine.
"""


def cli_main(argv=None) -> int:
    """Entry point for `spvmpi theory [--format markdown|json|latex]` (delegated from spvmpi.cli)."""
    from spvmpi.theory.render import main
    return main(argv)


__all__ = ["cli_main"]
