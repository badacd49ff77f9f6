"""Ensembles of tasks: job specs, one task's simulation, the task files, the MPI runner.

Modules: ``fields`` (every job field declared once), ``jobspec`` (TOML to a validated JobSpec,
pure), ``identity`` (canonical form, spec hash, task ids, seeds), ``frames`` (the frame
schedule), ``expand`` (JobSpec to Tasks), ``simulate`` (one task in
segments with checkpoints), ``taskfile`` (the HDF5 task files, checkpoints and run summary),
``runner`` (MPI scheduling, signals, progress), ``runfolder``, ``schedule``, ``estimate``,
``integrity``, ``lock``, ``progress``, ``signals``, ``status``, ``summary``, ``world`` and
``workqueue`` (the only users of mpi4py). The engine never imports this package, and this
package never imports the analysis but its statistics (``spvmpi.analysis.stats``); the
adaptive refine workflow, which needs both, is :mod:`spvmpi.refine`.
"""
