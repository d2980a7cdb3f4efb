# The double integrator of double_integrator.yaml with a model known only to a set: the
# actuator gain is within -10 % .. +10 % of its nominal value, the velocity decays by up to 3 %
# per step, and an unknown drift of at most 0.02 per axis acts at every step. The controller
# acts on the nominal model (system.A, B); the certified bounds hold for every model in the
# convex hull of system.models and every drift in system.q_uncertain (README: "Models known
# only to a set"). `mtimdp simulate --model vertex:0|vertex:1|random` runs a true system.
name: double_integrator_uncertain
seed: 0
horizon: 5
method: mtp
system:
  A: [[1, 1], [0, 1]]
  B: [[0.5, 0], [0, 1]]
  models:
    - {A: [[1, 1], [0, 0.97]], B: [[0.45, 0], [0, 0.9]]}
    - {A: [[1, 1], [0, 1]], B: [[0.55, 0], [0, 1.1]]}
  q_uncertain: {lower: [-0.02, -0.02], upper: [0.02, 0.02]}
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
unsafe: []
noise:
  generator: gaussian
  mean: [0, 0]
  cov: [[0.15, 0], [0, 0.15]]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-8
targets:
  shapes: [[2, 1], [1, 2]]
  singletons: false
unseen:
  rule: window
  pilot: 1000
  margin: 1
labelling:
  goal: inner
simulate:
  starts: 40
  runs: 200
  delta: 1.0e-6
  model: vertex:0
expect:                  # CI gate (`mtimdp batch`); measured 0.5930 and 0.6413, minus 0.005
  min_reach_fraction: 0.588
  min_lower_bound: 0.636
  at: [-2.5, -2.5]
  max_violations: 0
