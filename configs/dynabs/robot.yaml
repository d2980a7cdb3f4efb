# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `robot`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (not listed there: RunFile.py defaults, 20000 samples,
# confidence 1e-8; horizon 16 steps chosen here, DynAbs's default is 'inf').
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Double integrator, tau = 1, single input: lump 2 makes the 2-step input matrix square.
name: dynabs_robot
seed: 0
horizon: 16
method: stp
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
goal:
  - {lower: [-1, -1], upper: [1, 1]}
unsafe: []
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
