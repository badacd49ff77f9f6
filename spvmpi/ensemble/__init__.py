"""Ensembles of tasks: job specs, one task's simulation, the task files, the MPI runner.

Modules: ``jobspec`` (TOML to validated JobSpec and Tasks, pure), ``simulate`` (one task in
segments with checkpoints), ``taskfile`` (the HDF5 task files, checkpoints and run summary),
``runner`` (MPI scheduling, signals, progress). The engine never imports this package.
"""
