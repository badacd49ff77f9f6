"""Tiny [refine] jobs shared by the refine tests (unit, MPI, faults): N = 16, short runs."""

#: a refine job's settings before its [refine] keys (format with out=RUN_DIR, append the keys)
BASE = """name = "t"
n_cells = 16
seed = 1
equilibration_steps = 10
production_steps = 100
series_every = 10
observables = ["phi", "chi_phi", "msd", "d_self"]
output = "{out}"
[frames]
every = 10
[refine]
"""
#: [refine] keys of a valid job over that base
GOOD = {"J": "[0.0, 1.0]", "p0": "[3.0, 4.2]", "target": "0.01", "budget_cell_steps": "1e9"}

#: a refine job whose p_c(J = 0) line is bracketed by the engine's own results at N = 16
#: (round 0 finds the crossing): used where a real round must be measured
BRACKETED_JOB = """name = "refine_mpi"
n_cells = 16
seed = 7
equilibration_steps = 200
production_steps = 800
series_every = 10
observables = ["phi", "chi_phi", "msd", "d_self"]
output = "{out}"
[frames]
every = 50
[refine]
J = [0.0]
p0 = [2.0, 4.2]                # rules 3 see no up-crossing of 1e-3 in [2.4, 4.2] at this seed
target = 0.01
budget_cell_steps = 1e6
crossing_replicas = 2
max_replicas = 2
max_rounds = 4
resolution = 0.01
"""
