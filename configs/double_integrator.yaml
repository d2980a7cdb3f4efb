# The paper's double integrator (Section V, Table I). 22x22 cells; the table's other partitions
# are 11, 15, 18 and 20 cells per axis (`mtimdp compare stp mtp --partitions 11,15,18,20,22`).
name: double_integrator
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
  seed: 1
confidence:
  beta: 1.0e-8
targets:
  shapes: [[2, 1], [1, 2]]   # pairs of edge-adjacent cells
  singletons: false
unseen:
  rule: window
  pilot: 1000
  margin: 1
labelling:
  goal: inner
simulate:
  starts: 40             # a seeded sample of the cells with an action (CI-sized)
  runs: 200
  delta: 1.0e-6          # per-start level: false-alarm bound 40 x 1e-6
expect:                  # CI gate (`mtimdp batch`); measured 0.6116 and 0.9578, minus 0.005
  min_reach_fraction: 0.606
  min_lower_bound: 0.952
  at: [-2.5, -2.5]
  max_violations: 0
