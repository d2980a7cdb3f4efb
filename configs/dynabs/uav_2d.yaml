# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `UAV --UAV_dim 2`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (--timebound 32, 3200 samples,
# confidence 0.01).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Two double integrators (x, vx, y, vy), tau = 1.
name: dynabs_uav_2d
seed: 0
horizon: 32
method: stp
system:
  A:
    - [1, 1, 0, 0]
    - [0, 1, 0, 0]
    - [0, 0, 1, 1]
    - [0, 0, 0, 1]
  B:
    - [0.5, 0]
    - [1, 0]
    - [0, 0.5]
    - [0, 1]
  lump: 2
  state_names: ["x [m]", "vx [m/s]", "y [m]", "vy [m/s]"]   # DynAbs gives no units: SI, tau = 1 s
domain:
  lower: [-7, -3, -7, -3]
  upper: [7, 3, 7, 3]
partition:
  cells: [7, 4, 7, 4]
inputs:
  lower: [-4, -4]
  upper: [4, 4]
goal:
  - {lower: [5, -3, 5, -3], upper: [7, 3, 7, 3]}
unsafe:
  - {lower: [-7, -3, 1, -3], upper: [-1, 3, 3, 3]}
  - {lower: [3, -3, -7, -3], upper: [7, 3, -3, 3]}
noise:
  generator: gaussian
  mean: [0, 0, 0, 0]
  cov:
    - [0.15, 0, 0, 0]
    - [0, 0.15, 0, 0]
    - [0, 0, 0.15, 0]
    - [0, 0, 0, 0.15]
  count: 3200
  seed: 1
confidence:
  # DynAbs's value is 0.01 (alpha_union 1: vacuous here): benchmarks/suite.py runs it for the
  # side-by-side figures; 1e-5 gives alpha_union below 0.01 at this partition.
  beta: 1.0e-5
targets:
  shapes: [[2, 1, 1, 1], [1, 2, 1, 1], [1, 1, 2, 1], [1, 1, 1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[-1, 1], [-1, 1], [-1, 1], [-1, 1]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: inner
