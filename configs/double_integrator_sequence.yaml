# A sequential task on the double integrator: visit region a, then region b, never entering c
# (co-safe LTLf). Regions are aligned with the 1 x 1 cells, so no label is uncertain.
name: double_integrator_sequence
seed: 0
horizon: 15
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
unsafe: []               # leaving the domain [-11, 11]^2 fails the task (the sink state)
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
  type: temporal
  regions:
    a: [{lower: [-6, -2], upper: [-3, 2]}]
    b: [{lower: [3, -2], upper: [6, 2]}]
    c: [{lower: [-1, -11], upper: [1, -3]}, {lower: [-1, 3], upper: [1, 11]}]
  ltlf: "F (a & F b) & G !c"
simulate:
  starts: 40             # a seeded sample of the cells with an action (CI-sized)
  runs: 400
  delta: 1.0e-6
expect:                  # CI gate (`mtimdp batch`); measured 0.5785 and 0.9351, minus 0.005
  min_reach_fraction: 0.573
  min_lower_bound: 0.93
  at: [-6.5, 3.5]
  max_violations: 0
