# A single-input double integrator (position, velocity; one force input): B = [0.5; 1] is not
# square, so the abstraction is built on the 2-step model x_{k+2} = A^2 x_k + B_2 v + w_2 with
# B_2 = [A B, B] square and invertible (`system.lump: 2`, as DynAbs does for its robot).
# The horizon counts time steps: 16 steps = 8 steps of the abstraction. The certificate speaks of
# the state at even times; the odd times are checked by `mtimdp simulate` only.
name: double_integrator_1input
seed: 0
horizon: 16
method: mtp
system:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  lump: 2
  state_names: ["position [m]", "velocity [m/s]"]
domain:
  lower: [-11, -11]
  upper: [11, 11]
partition:
  cells: [22, 22]
inputs:
  lower: [-2]            # the per-step input box U; the 2-step box U^2 is formed by the lump
  upper: [2]
goal:
  - {lower: [-2, -2], upper: [2, 2]}
unsafe:
  - {lower: [-11, 6], upper: [-6, 11]}
noise:
  generator: gaussian    # per-step noise w; `count` lumped samples, each from 2 per-step draws
  mean: [0, 0]
  cov: [[0.05, 0], [0, 0.05]]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-8
targets:
  shapes: [[2, 1], [1, 2]]
  singletons: true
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
expect:                  # CI gate (`mtimdp batch`); measured 0.4587 and 0.9960, minus 0.005
  min_reach_fraction: 0.453
  min_lower_bound: 0.991
  at: [6.5, -0.5]
  max_violations: 0
