# Example 1 of the paper: x+ = x - u + w. With single-cell targets no action is enabled anywhere
# (each Pre set is a cell shifted by half a cell); pairs of cells adjacent along x cover every cell.
name: example1
seed: 0
horizon: 50
method: mtp
system:
  A: [[1, 0], [0, 1]]
  B: [[-1, 0], [0, -1]]
domain:
  lower: [-25, -25]
  upper: [25, 25]
partition:
  cells: [50, 50]
inputs:
  lower: [0, 0.5]
  upper: [1, 1.5]
goal:
  - {lower: [-25, -25], upper: [25, -24]}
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
  shapes: [[2, 1]]       # two cells adjacent along x
  singletons: false
unseen:
  rule: window           # sound: window chosen from a pilot split of the samples
  pilot: 1000
  margin: 1
labelling:
  goal: inner
simulate:
  starts: 40             # a seeded sample of the cells with an action (CI-sized)
  runs: 200
  delta: 1.0e-6          # per-start level: false-alarm bound 40 x 1e-6
expect:                  # CI gate (`mtimdp batch`); measured 0.9804 and 0.8445, minus 0.005
  min_reach_fraction: 0.975
  min_lower_bound: 0.839
  at: [20.5, -11.5]
  max_violations: 0
