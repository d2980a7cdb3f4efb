# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `UAV --UAV_dim 3`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (--timebound 32, 6400 samples,
# confidence 1e-8 (the default; the script passes none)).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Three double integrators (x, vx, y, vy, z, vz), tau = 1. DEVIATION: DynAbs's JAIR runs use
# --nongaussian_noise (resampled turbulence data, input/TurbulenceNoise_N=1000.csv, not
# shipped here); this config uses the model's Gaussian noise (cov 0.15 I per step), which
# is what DynAbs itself uses without that flag.
name: dynabs_uav_3d
seed: 0
horizon: 32
method: stp
system:
  A:
    - [1, 1, 0, 0, 0, 0]
    - [0, 1, 0, 0, 0, 0]
    - [0, 0, 1, 1, 0, 0]
    - [0, 0, 0, 1, 0, 0]
    - [0, 0, 0, 0, 1, 1]
    - [0, 0, 0, 0, 0, 1]
  B:
    - [0.5, 0, 0]
    - [1, 0, 0]
    - [0, 0.5, 0]
    - [0, 1, 0]
    - [0, 0, 0.5]
    - [0, 0, 1]
  lump: 2
  state_names: ["x [m]", "vx [m/s]", "y [m]", "vy [m/s]", "z [m]", "vz [m/s]"]   # DynAbs gives no units: SI, tau = 1 s
domain:
  lower: [-15, -2.25, -9, -2.25, -7, -2.25]
  upper: [15, 2.25, 9, 2.25, 7, 2.25]
partition:
  cells: [15, 3, 9, 3, 7, 3]
inputs:
  lower: [-4, -4, -4]
  upper: [4, 4, 4]
goal:
  - {lower: [11, -2.25, 1, -2.25, -7, -2.25], upper: [15, 2.25, 5, 2.25, -3, 2.25]}
unsafe:
  - {lower: [-11, -2.25, -1, -2.25, -7, -2.25], upper: [-5, 2.25, 9, 2.25, -5, 2.25]}
  - {lower: [-11, -2.25, 5, -2.25, -5, -2.25], upper: [-5, 2.25, 9, 2.25, 5, 2.25]}
  - {lower: [-11, -2.25, -1, -2.25, -5, -2.25], upper: [-5, 2.25, 3, 2.25, 3, 2.25]}
  - {lower: [-1, -2.25, 1, -2.25, -7, -2.25], upper: [3, 2.25, 9, 2.25, -1, 2.25]}
  - {lower: [-1, -2.25, 1, -2.25, 3, -2.25], upper: [3, 2.25, 9, 2.25, 5, 2.25]}
  - {lower: [-1, -2.25, 1, -2.25, -1, -2.25], upper: [3, 2.25, 3, 2.25, 3, 2.25]}
  - {lower: [-1, -2.25, 7, -2.25, -1, -2.25], upper: [3, 2.25, 9, 2.25, 3, 2.25]}
  - {lower: [-1, -2.25, -3, -2.25, -7, -2.25], upper: [3, 2.25, 1, 2.25, 7, 2.25]}
  - {lower: [3, -2.25, -3, -2.25, -7, -2.25], upper: [9, 2.25, 1, 2.25, -1, 2.25]}
  - {lower: [-11, -2.25, -5, -2.25, -7, -2.25], upper: [-7, 2.25, -1, 2.25, 1, 2.25]}
  - {lower: [-1, -2.25, -9, -2.25, -7, -2.25], upper: [3, 2.25, -3, 2.25, -5, 2.25]}
  - {lower: [-1, -2.25, -9, -2.25, 3, -2.25], upper: [3, 2.25, -3, 2.25, 7, 2.25]}
  - {lower: [11, -2.25, -9, -2.25, -7, -2.25], upper: [15, 2.25, -5, 2.25, -5, 2.25]}
  - {lower: [9, -2.25, 5, -2.25, -7, -2.25], upper: [15, 2.25, 9, 2.25, 1, 2.25]}
noise:
  generator: gaussian
  mean: [0, 0, 0, 0, 0, 0]
  cov:
    - [0.15, 0, 0, 0, 0, 0]
    - [0, 0.15, 0, 0, 0, 0]
    - [0, 0, 0.15, 0, 0, 0]
    - [0, 0, 0, 0.15, 0, 0]
    - [0, 0, 0, 0, 0.15, 0]
    - [0, 0, 0, 0, 0, 0.15]
  count: 6400
  seed: 1
confidence:
  beta: 1.0e-08
targets:
  shapes: [[2, 1, 1, 1, 1, 1], [1, 2, 1, 1, 1, 1], [1, 1, 2, 1, 1, 1], [1, 1, 1, 2, 1, 1], [1, 1, 1, 1, 2, 1], [1, 1, 1, 1, 1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[-1, 1], [-1, 1], [-1, 1], [-1, 1], [-1, 1], [-1, 1]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: inner
