"""The functional core: plain arrays and jitted kernels, no MPI, no files, no command line.

Modules: ``params`` (ModelParams), ``schemes`` and ``series`` (numba-free registries),
``structs`` (the named tuples passed to the kernels), ``tessellation`` (the periodic Delaunay
arrays and shared kernels), ``delaunay`` (first triangulation, scipy), ``prefilter``, ``flips``
and ``substeps`` (keeping it Delaunay as cells move), ``ordering`` (space-filling-curve
renumbering), ``geometry`` (Voronoi vertices, areas, perimeters), ``forces`` (energy and
analytic forces), ``kinematics`` (velocities and polarity updates), ``steps`` (one step
function per scheme), ``recorder`` (series and frames), ``dynamics`` (the fused step loop),
``advance`` (argument checks and record buffers), ``tissue`` (the user-facing Tissue), ``jit``
(the JIT flags of every kernel and the cache folder keyed on the engine's sources),
``invariants`` (the one checker of a state's invariants, one tolerance rule), ``state``
(TissueState, the one schema of an engine state). Files are written at the edge, by
:mod:`spvmpi.io`.
Units: length √A0, time 1/(μ K_A A0).
"""
