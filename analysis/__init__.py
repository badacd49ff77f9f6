"""Observables, phase classification, figures and reports from spvmpi run folders.

Modules (see docs/ANALYSIS.md): ``load`` (run folders, lazy task handles over
spvmpi.ensemble.taskfile), ``measure`` (one compute function per registered observable,
spvmpi.observables), ``schedule`` (frame schedules, pairing by lag), ``stats`` (time averages,
replica combination, jackknife), ``vicsek`` (phi, chi_phi), ``motion`` (MSD, D_self, MSD_theta,
alpha_2, Q, chi_4, tau_Q), ``structure`` (MSS_nn, tau_cage, displacement maps,
C(x_par, x_perp)), ``phases`` (the one classification, transition lines with errors, phase
diagram), ``figures`` (matplotlib figures, any backend), ``pipeline`` (``analyze_run``, ``main`` for
``spvmpi analyze``), ``report`` (``spvmpi report``), ``comparison`` (theory against
simulation, the one fitted k), ``reproduction`` (the paper's claims from committed reduced
data), ``paper_scale`` (the paper-scale reduction and report), ``synthetic`` (exact test
processes and task files), ``memprobe``.
Submodules are imported on demand, so ``import spvmpi.analysis`` does not load matplotlib.
"""
