# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `spacecraft_2D`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (--timebound 32, 3200 samples,
# confidence 0.01).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Planar Clohessy-Wiltshire dynamics (x, y, vx, vy), exact discretization, tau = 1 s, GEO.
name: dynabs_spacecraft_2d
seed: 0
horizon: 32
method: stp
system:
  A:
    - [1.0000000079763307, 0, 0.999999999113741, 7.292155929642358e-05]
    - [-3.877642835731915e-13, 1, -7.292155929642358e-05, 0.9999999964549645]
    - [1.5952660939258985e-08, 0, 0.9999999973412231, 0.00014584311628194088]
    - [-1.163292911648893e-12, 0, -0.00014584311628194088, 0.9999999893648925]
  B:
    - [0.999999999113741, 7.292155929642358e-05]
    - [-7.292155929642358e-05, 0.9999999964549645]
    - [0.9999999973412231, 0.00014584311628194088]
    - [-0.00014584311628194088, 0.9999999893648925]
  lump: 2
  state_names: ["x [km]", "y [km]", "vx [km/s]", "vy [km/s]"]   # relative to the target (CWH)
domain:
  lower: [-4.6, -2, -4, -4]
  upper: [2.2, 21.2, 4, 4]
partition:
  cells: [17, 29, 5, 5]
inputs:
  lower: [-2, -2]
  upper: [2, 2]
goal:
  - {lower: [-0.2, -0.4, -4, -4], upper: [0.2, 0.4, 4, 4]}
unsafe:
  - {lower: [-1, 8, -4, -4], upper: [1, 12, 4, 4]}
noise:
  generator: gaussian
  mean: [0, 0, 0, 0]
  cov:
    - [0.01, 0, 0, 0]
    - [0, 0.01, 0, 0]
    - [0, 0, 0.001, 0]
    - [0, 0, 0, 0.001]
  count: 3200
  seed: 1
confidence:
  # DynAbs's value is 0.01 (alpha_union 0.18: weak here): benchmarks/suite.py runs it for the
  # side-by-side figures; 1e-5 gives alpha_union below 0.01 at this partition.
  beta: 1.0e-5
targets:
  shapes: [[2, 1, 1, 1], [1, 2, 1, 1], [1, 1, 2, 1], [1, 1, 1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[-1, 1], [-1, 1], [0, 0], [0, 0]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: inner
