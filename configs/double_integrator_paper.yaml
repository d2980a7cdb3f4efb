# Paper-compatible variant of double_integrator.yaml: reproduces Table I, not certified.
# `mtimdp compare stp mtp` builds it in the paper mode and, beside it, without the paper section.
# The paper's double integrator (Section V, Table I). 22x22 cells; the table's other partitions
# are 11, 15, 18 and 20 cells per axis (`mtimdp compare stp mtp --partitions 11,15,18,20,22`).
name: double_integrator_paper
seed: 0
horizon: 5
method: mtp
system:
  A: [[1, 1], [0, 1]]
  B: [[0.5, 0], [0, 1]]
  state_names: ["position [m]", "velocity [m/s]"]
domain:
  lower: [-11, -11]
  upper: [11, 11]
partition:
  cells: [22, 22]
inputs:
  lower: [-2, -3]
  upper: [4, 3]
goal:
  - {lower: [-2, -2], upper: [2, 2]}
unsafe: []               # leaving the domain [-11, 11]^2 is the failure (the sink state)
noise:
  generator: gaussian
  mean: [0, 0]
  cov: [[0.15, 0], [0, 0.15]]
  count: 20000
  seed: 33               # a draw whose seen offsets match the paper's run (9, 9, 13 at 18, 20, 22 cells); see README
confidence:
  beta: 1.0e-8
targets:
  shapes: [[2, 1], [1, 2]]   # pairs of edge-adjacent cells
  singletons: false
unseen:
  rule: drop             # the paper's code: cells without a sample are dropped (NOT sound)
labelling:
  goal: overlap          # every cell touching the goal is goal (the paper's code; optimistic)
paper:                   # the paper's Table I reading of MTP (mtimdp_cli/paper_mode.py): NOT sound
  mtp_rows: both         # every cell of a pair is a sub-region (L = 2), not only the c* rule's
  lower_floor: 1.0e-4    # every listed successor's lower bound >= 1e-4 (DynAbs's Pmin)
  count: dynabs          # transitions as DynAbs writes them (self-loops of cells without action, +3)
  alpha: enabled_pairs   # alpha = beta x N x (enabled pairs) x 2, as in Table I
simulate:
  starts: 40             # a seeded sample of the cells with an action (CI-sized)
  runs: 200
  delta: 1.0e-6          # per-start level: false-alarm bound 40 x 1e-6
expect:                  # CI gate (`mtimdp batch`); measured 0.6694 and 0.9473, minus 0.005
  min_reach_fraction: 0.664
  min_lower_bound: 0.942
  at: [8.5, -3.5]
  max_violations: 0
