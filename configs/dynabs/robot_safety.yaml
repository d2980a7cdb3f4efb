# Safety on DynAbs's robot (LAVA-LAB/DynAbs JAIR22 benchmark `robot`: system, noise, partition
# and confidence from models/JAIR22_models.py and RunFile.py defaults, as in
# configs/dynabs/robot.yaml): stay inside the domain and out of the two unsafe boxes for
# K = 24 time steps (12 lumped steps). The task, the unsafe boxes and the horizon are ours, not
# DynAbs's. No goal set; the certified value is the lower bound on staying safe at the lumped
# times 0, 2, 4, ... (lump 2); the every-step rate of `simulate` (also failed by an unsafe cell
# or leaving the domain at the odd time steps) is a simulation figure only. Boxes aligned with
# the 2 x 2 cells (boundaries at odd integers).
name: dynabs_robot_safety
seed: 0
horizon: 24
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
unsafe:                    # and leaving the domain [-21, 21]^2 (the sink state)
  - {lower: [-11, 5], upper: [-3, 13]}
  - {lower: [3, -13], upper: [11, -5]}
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
  type: safety
simulate:
  starts: 40               # a seeded sample of the cells with an action (CI-sized)
  runs: 400
  delta: 1.0e-6
expect:                    # CI gate (`mtimdp batch`); measured 0.4875 and 0.9827, minus 0.005
  min_reach_fraction: 0.482
  min_lower_bound: 0.977
  at: [0, 0]
  max_violations: 0
