"""File formats and atomic I/O at the edge of the package (the engine writes no files).

* :mod:`spvmpi.io.atomic`: :func:`~spvmpi.io.atomic.atomic_write`, the write-then-rename every
  result file goes through (a reader never sees half a file).
* :mod:`spvmpi.io.gsd`: GSD trajectories in and out (HOOMD schema): a tissue to a one-frame file
  and back bit for bit, frames of a trajectory, a configuration without the engine.

Imports only the engine (for :class:`~spvmpi.Tissue`, on first use); the ensemble, the analysis
and the command line build on it.
"""
