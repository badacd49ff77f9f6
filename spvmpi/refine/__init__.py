"""Adaptive phase lines (docs/REFINE.md): rounds of grown job specs on one run folder.

A workflow above the ensemble and the analysis, which it composes: each round runs with the
ensemble (:func:`spvmpi.ensemble.runner.run_job`) and is measured with the analysis.

* :mod:`spvmpi.refine.plan`: the pure part (the ``[refine]`` table, lines, where to add points).
* :mod:`spvmpi.refine.run`: the driver (rounds on a run folder, the analysis settings it plans
  with recorded in ``refine_analysis.json``, prices, the command line).
* :mod:`spvmpi.refine.forecast`: the dry run's task count, the rounds simulated on synthetic
  lines whose shape and noise are fitted to the committed refinements.
"""
