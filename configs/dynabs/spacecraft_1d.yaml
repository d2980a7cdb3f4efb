# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `spacecraft_1D`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (not listed there: RunFile.py
# defaults, 20000 samples, confidence 1e-8; horizon 16 steps chosen here).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Out-of-plane Clohessy-Wiltshire dynamics (z, vz), exact discretization, tau = 1 s, GEO.
# The goal box [-0.2, 0.2]^2 lies inside no cell of the 5 x 5 partition, so the goal is
# labelled as DynAbs does: every cell overlapping it (OPTIMISTIC, flagged).
name: dynabs_spacecraft_1d
seed: 0
horizon: 16
method: stp
system:
  A:
    - [0.9999999973412231, 0.999999999113741]
    - [-5.317553646419662e-09, 0.9999999973412231]
  B:
    - [0.999999999113741]
    - [0.9999999973412231]
  lump: 2
  state_names: ["z [km]", "vz [km/s]"]   # out of plane, relative to the target (CWH)
domain:
  lower: [-2, -2]
  upper: [2, 2]
partition:
  cells: [5, 5]
inputs:
  lower: [-2]
  upper: [2]
goal:
  - {lower: [-0.2, -0.2], upper: [0.2, 0.2]}
unsafe: []
noise:
  generator: gaussian
  mean: [0, 0]
  cov:
    - [0.001, 0]
    - [0, 0.001]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-08
targets:
  shapes: [[2, 1], [1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[0, 0], [0, 0]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: overlap
