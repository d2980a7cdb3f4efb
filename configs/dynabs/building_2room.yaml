# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `building_2room`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (--timebound 32, 3200 samples,
# confidence 0.01).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Euler discretization A = I + 15 A_c, B = 15 B_c, q = 15 W_c (tau = 15 min) of the BAS
# two-zone model; inputs: supply-air temperatures [14, 26], boiler temperatures 75 +- 10.
name: dynabs_building_2room
seed: 0
horizon: 32
method: stp
system:
  A:
    - [0.8424759292289995, 0.05374102425008373, -0.00838155057326918, 0]
    - [0.05151589111599935, 0.8435060921681748, 0, -0.006445882767391733]
    - [0.06675, 0, 0.8970625, 0]
    - [0, 0.06675, 0, 0.8970625]
  B:
    - [0.058423572844102226, 0, 0, 0]
    - [0, 0.059908008367218185, 0, 0]
    - [0, 0, 0.036187500000000004, 0]
    - [0, 0, 0, 0.036187500000000004]
  q: [1.2290589322742014, 1.074849087958262, 0, 0]
  lump: 1
  state_names: ["zone 1 temperature [°C]", "zone 2 temperature [°C]", "radiator 1 temperature [°C]", "radiator 2 temperature [°C]"]
domain:
  lower: [17.9, 17.9, 37.4, 37.4]
  upper: [22.1, 22.1, 39.2, 39.2]
partition:
  cells: [21, 21, 9, 9]
inputs:
  lower: [14, 14, 65, 65]
  upper: [26, 26, 85, 85]
goal:
  - {lower: [19.9, 19.9, 37.4, 37.4], upper: [20.1, 20.1, 39.2, 39.2]}
unsafe: []
noise:
  generator: gaussian
  mean: [0, 0, 0, 0]
  cov:
    - [0.010000000000000002, 0, 0, 0]
    - [0, 0.010000000000000002, 0, 0]
    - [0, 0, 0.010000000000000002, 0]
    - [0, 0, 0, 0.010000000000000002]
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
  window: [[-2, 2], [-2, 2], [-2, 2], [-2, 2]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: inner
