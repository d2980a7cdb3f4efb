# A 3-D scale model (issue: performance and scale): a triple integrator with an invertible B,
# 40 x 40 x 32 = 51,200 cells. Single-target abstraction by default (`--method mtp` works too,
# with the anchor lattice below keeping the number of target sets bounded).
name: triple_integrator
seed: 0
horizon: 20
method: stp
system:
  A: [[1, 1, 0.5], [0, 1, 1], [0, 0, 1]]
  B: [[0.5, 0, 0], [0, 1, 0], [0, 0, 1]]
  state_names: ["position [m]", "velocity [m/s]", "acceleration [m/s^2]"]
domain:
  lower: [-10, -10, -10]
  upper: [10, 10, 10]
partition:
  cells: [40, 40, 32]
inputs:
  lower: [-2, -1, -1]
  upper: [2, 1, 1]
goal:
  - {lower: [-1, -1, -1.25], upper: [1, 1, 1.25]}
unsafe:
  - {lower: [4, -10, -10], upper: [5, -4, 10]}
noise:
  generator: gaussian
  mean: [0, 0, 0]
  cov: [[0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.02]]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-8
targets:
  shapes: [[2, 1, 1]]
  singletons: true
  lattice: [2, 2, 2]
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
expect:                  # CI gate (`mtimdp batch`); measured 0.1193 and 0.8235, minus 0.005
  min_reach_fraction: 0.114
  min_lower_bound: 0.818
  at: [-3.25, 3.25, -1.5625]
  max_violations: 0
