# Scale model: Example 1 of the paper on a 200 x 200 grid (issue: performance and scale).
# Build + solve in well under a minute; `targets.lattice` / `max_per_cell` bound the target sets.
name: example1_fine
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
  cells: [200, 200]      # 40,000 cells (cell width 0.25)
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
  singletons: true       # single cells are enough on this fine grid; pairs still help at borders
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
expect:                  # CI gate (`mtimdp batch`); measured 0.9951 and 0.8559, minus 0.005
  min_reach_fraction: 0.99
  min_lower_bound: 0.85
  at: [0.375, -9.625]
  max_violations: 0
