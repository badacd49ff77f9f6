"""Observables, phase classification, figures and reports from spvmpi run folders.

Modules (see docs/ANALYSIS.md): ``load`` (run folders, lazy task handles), ``schedule`` (frame
schedules, pairing by lag), ``stats`` (blocking, jackknife, replicas, bootstrap), ``vicsek``
(phi, chi_phi), ``dynamics`` (MSD, D_self, MSD_theta, alpha_2, Q, chi_4, tau_Q), ``structure``
(MSS_nn, tau_cage, displacement maps, C(x_par, x_perp)), ``phases`` (labels, transition lines,
phase diagram), ``figures`` (matplotlib, Agg), ``pipeline`` (``analyze_run``, ``main`` for
``spvmpi analyze``), ``synthetic`` (exact test processes and task files), ``memprobe``.
Submodules are imported on demand, so ``import analysis`` does not load matplotlib.
"""
