# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `spacecraft`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (--timebound 32, 3200 samples (also
# 20000), confidence 7.86e-9).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Clohessy-Wiltshire relative dynamics, exact discretization with tau = 1 s, GEO orbit
# (mu = 3.986e5 km^3/s^2, r0 = 42164 km, n = sqrt(mu / r0^3)).
name: dynabs_spacecraft
seed: 0
horizon: 32
method: stp
system:
  A:
    - [1.0000000079763307, 0, 0, 0.999999999113741, 7.292155929642358e-05, 0]
    - [-3.877642835731915e-13, 1, 0, -7.292155929642358e-05, 0.9999999964549645, 0]
    - [0, 0, 0.9999999973412231, 0, 0, 0.999999999113741]
    - [1.5952660939258985e-08, 0, 0, 0.9999999973412231, 0.00014584311628194088, 0]
    - [-1.163292911648893e-12, 0, 0, -0.00014584311628194088, 0.9999999893648925, 0]
    - [0, 0, -5.317553646419662e-09, 0, 0, 0.9999999973412231]
  B:
    - [0.999999999113741, 7.292155929642358e-05, 0]
    - [-7.292155929642358e-05, 0.9999999964549645, 0]
    - [0, 0, 0.999999999113741]
    - [0.9999999973412231, 0.00014584311628194088, 0]
    - [-0.00014584311628194088, 0.9999999893648925, 0]
    - [0, 0, 0.9999999973412231]
  lump: 2
  state_names: ["x [km]", "y [km]", "z [km]", "vx [km/s]", "vy [km/s]", "vz [km/s]"]   # relative to the target (CWH; mu in km^3/s^2)
domain:
  lower: [-3.4, -2, -2, -4, -4, -2]
  upper: [1, 16.4, 2, 4, 4, 2]
partition:
  cells: [11, 23, 5, 5, 5, 5]
inputs:
  lower: [-2, -2, -2]
  upper: [2, 2, 2]
goal:
  - {lower: [-0.2, -0.4, -0.4, -4, -4, -2], upper: [0.2, 0.4, 0.4, 4, 4, 2]}
unsafe:
  - {lower: [-1, 6, -2, -4, -4, -2], upper: [1, 12.4, 2, 4, 4, 2]}
noise:
  generator: gaussian
  mean: [0, 0, 0, 0, 0, 0]
  cov:
    - [0.1, 0, 0, 0, 0, 0]
    - [0, 0.1, 0, 0, 0, 0]
    - [0, 0, 0.01, 0, 0, 0]
    - [0, 0, 0, 0.01, 0, 0]
    - [0, 0, 0, 0, 0.01, 0]
    - [0, 0, 0, 0, 0, 0.01]
  count: 3200
  seed: 1
confidence:
  beta: 7.86e-09
targets:
  shapes: [[2, 1, 1, 1, 1, 1], [1, 2, 1, 1, 1, 1], [1, 1, 2, 1, 1, 1], [1, 1, 1, 2, 1, 1], [1, 1, 1, 1, 2, 1], [1, 1, 1, 1, 1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[-5, 5], [-2, 2], [-1, 1], [0, 0], [0, 0], [-1, 1]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: inner
