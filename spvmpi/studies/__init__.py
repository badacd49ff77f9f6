"""Studies of the engine itself and the simulations behind the theory's committed data.

Modules: ``bench`` (speed), ``accuracy`` (error against run time for each scheme),
``stability`` (stiff and extreme cases), ``normal_modes`` (the engine side of
:mod:`spvmpi.theory.normal_modes`: relax, Hessian, predict, simulate), ``normal_modes_study``
and ``flock_study`` (the data files under docs/theory_data/). Each study may use the engine,
the theory and the analysis; nothing below imports a study.
"""
