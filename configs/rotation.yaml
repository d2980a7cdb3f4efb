# A 2-D system whose A rotates the state by 22.5 degrees and contracts it by 0.9, steered by a
# small input box |u_i| <= 0.6. The partition decides everything: a rotated cell of width w
# spans 1.31 w per axis, and only when that fits in the input box (w < 0.92) can one input
# steer a whole cell to a target. 20 x 20 cells (w = 1) certify almost nothing, 40 x 40 almost
# everything: `mtimdp sweep configs/rotation.yaml --set partition.cells=[20,30,40,50] --best
# mean_lower` finds it (README, "Sweeps").
name: rotation
seed: 0
horizon: 20
method: mtp
system:
  A: [[0.8315, -0.3444], [0.3444, 0.8315]]   # 0.9 x rotation by pi/8
  B: [[1, 0], [0, 1]]
domain:
  lower: [-10, -10]
  upper: [10, 10]
partition:
  cells: [20, 20]
inputs:
  lower: [-0.6, -0.6]
  upper: [0.6, 0.6]
goal:
  - {lower: [-2, -2], upper: [2, 2]}
unsafe: []               # leaving the domain is the failure
noise:
  generator: gaussian
  mean: [0, 0]
  cov: [[0.005, 0], [0, 0.005]]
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
expect:                  # CI gate (`mtimdp batch`); measured 0.04 (20 x 20 certifies only the goal
  min_reach_fraction: 0.035   # cells, see above) and 1.0 at a goal cell, minus 0.005
  min_lower_bound: 0.995
  at: [0.5, 0.5]
  max_violations: 0
