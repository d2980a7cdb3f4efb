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
