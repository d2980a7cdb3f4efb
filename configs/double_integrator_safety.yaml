# Safety on the double integrator: stay inside the domain and out of the two unsafe boxes for
# K = 10 steps. No goal set; the certified value is the lower bound on staying safe.
name: double_integrator_safety
seed: 0
horizon: 10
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
unsafe:                  # and leaving the domain [-11, 11]^2 (the sink state)
  - {lower: [-11, 6], upper: [-5, 11]}
  - {lower: [5, -11], upper: [11, -6]}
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
  type: safety
simulate:
  starts: 40             # a seeded sample of the cells with an action (CI-sized)
  runs: 400
  delta: 1.0e-6
expect:                  # CI gate (`mtimdp batch`); measured 0.5207 and 0.9849, minus 0.005
  min_reach_fraction: 0.515
  min_lower_bound: 0.979
  at: [-8.5, 0.5]
  max_violations: 0
