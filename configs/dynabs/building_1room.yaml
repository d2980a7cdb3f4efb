# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `building_1room`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (--timebound 4/8/16/64/inf, 3200 samples,
# confidence 0.01; this config: 64).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Euler discretization A = I + 15 A_c, B = 15 B_c, q = 15 W_c (tau = 15 min) of the BAS
# one-zone model (Cauchi & Abate 2018 parameters as DynAbs lists them).
name: dynabs_building_1room
seed: 0
horizon: 64
method: stp
system:
  A:
    - [0.8820124554462689, 0.005822947459545074]
    - [0.013349999999999999, 0.962525]
  B:
    - [0.058423572844102226, 0]
    - [0, 0.024125]
  q: [0.9603538110237828, 1.326875]
  lump: 1
  state_names: ["zone temperature [°C]", "radiator temperature [°C]"]
domain:
  lower: [19.1, 36]
  upper: [22.9, 40]
partition:
  cells: [19, 20]
inputs:
  lower: [14, -10]
  upper: [28, 10]
goal:
  - {lower: [20.9, 36], upper: [21.1, 40]}
unsafe: []
noise:
  generator: gaussian
  mean: [0, 0]
  cov:
    - [0.02, 0]
    - [0, 0.1]
  count: 3200
  seed: 1
confidence:
  # DynAbs's value is 0.01 (alpha_union 1: vacuous here): benchmarks/suite.py runs it for the
  # side-by-side figures; 1e-5 gives alpha_union below 0.01 at this partition.
  beta: 1.0e-5
targets:
  shapes: [[2, 1], [1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[-3, 3], [-6, 6]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: inner
