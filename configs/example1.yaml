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
  runs: 300              # trajectories per start for `mtimdp simulate` / `mtimdp run`
