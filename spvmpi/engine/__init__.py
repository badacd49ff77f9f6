"""The functional core: plain arrays and jitted kernels, no MPI, no files, no command line.

Modules: ``params`` (ModelParams), ``tessellation`` (periodic Delaunay topology and flips),
``geometry`` (Voronoi vertices, areas, perimeters), ``forces`` (energy and analytic forces),
``dynamics`` (the step schemes and the fused step loop), ``tissue`` (the user-facing Tissue).
Units: length √A0, time 1/(μ K_A A0).
"""
