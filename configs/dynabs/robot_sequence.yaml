# A sequential task on DynAbs's robot (LAVA-LAB/DynAbs JAIR22 benchmark `robot`: system, noise,
# partition and confidence from models/JAIR22_models.py and RunFile.py defaults, as in
# configs/dynabs/robot.yaml): visit region a, then region b, never entering c (co-safe LTLf).
# The task, its regions and the horizon are ours, not DynAbs's. Double integrator, tau = 1, one
# input, lump 2: the certificate speaks of the state at the lumped times 0, 2, 4, ...; labels
# (a, b, c) are read there only. Regions are aligned with the 2 x 2 cells (boundaries at odd
# integers), so no label is uncertain. c is two walls at position [-3, 3]: at the lumped times
# the robot must cross the middle slowly (|velocity| < 5). Between them nothing is certified:
# in closed loop most successful runs are in c at some odd time step (tests/test_lumped_tasks.py),
# and `simulate`'s every-step event does not see it (it checks the unsafe set and the domain).
name: dynabs_robot_sequence
seed: 0
horizon: 24                # time steps: 12 lumped steps (32 gives the same figures to 1e-4)
method: mtp
system:
  A:
    - [1, 1]
    - [0, 1]
  B:
    - [0.5]
    - [1]
  lump: 2
  state_names: ["position [m]", "velocity [m/s]"]   # DynAbs gives no units: SI, tau = 1 s
domain:
  lower: [-21, -21]
  upper: [21, 21]
partition:
  cells: [21, 21]
inputs:
  lower: [-5]
  upper: [5]
unsafe: []                 # leaving the domain [-21, 21]^2 fails the task (the sink state)
noise:
  generator: gaussian
  mean: [0, 0]
  cov:
    - [0.15, 0]
    - [0, 0.15]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-08
targets:
  shapes: [[2, 1], [1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[-1, 1], [-1, 1]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: inner
spec:
  type: temporal
  regions:
    a: [{lower: [-13, -3], upper: [-7, 3]}]
    b: [{lower: [7, -3], upper: [13, 3]}]
    c: [{lower: [-3, -21], upper: [3, -5]}, {lower: [-3, 5], upper: [3, 21]}]
  ltlf: "F (a & F b) & G !c"
simulate:
  starts: 40               # a seeded sample of the cells with an action (CI-sized)
  runs: 400
  delta: 1.0e-6
expect:                    # CI gate (`mtimdp batch`); measured 0.5057 and 0.9924, minus 0.005
  min_reach_fraction: 0.500
  min_lower_bound: 0.987
  at: [-16, 0]
  max_violations: 0
