# The double integrator of configs/double_integrator.yaml with no step bound: reach the goal
# eventually, never leaving the domain; interval iteration to spec.tolerance.
name: double_integrator_inf
seed: 0
horizon: inf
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
spec:
  type: reach_avoid
  tolerance: 1.0e-6
simulate:
  starts: 40             # a seeded sample of the cells with an action (CI-sized)
  runs: 400
  delta: 1.0e-6
expect:                  # CI gate (`mtimdp batch`); measured 0.6240 and 0.9950, minus 0.005
  min_reach_fraction: 0.619
  min_lower_bound: 0.99
  at: [-5.5, -0.5]
  max_violations: 0
