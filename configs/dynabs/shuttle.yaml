# DynAbs (LAVA-LAB/DynAbs) JAIR22 benchmark `shuttle`: models/JAIR22_models.py, specification
# models/JAIR22_specifications.py, run settings run_experiments_JAIR22.sh (--timebound 16, 1600 samples,
# confidence 0.01).
# Facts only (numbers recomputed with numpy/scipy); the partition is DynAbs's `boundary` box
# with `number` cells per axis; DynAbs's 'all' entries are the domain's extent on that axis.
# Spacecraft rendezvous (SReachTools), DynAbs's half-step variant A = (A0 - I)/2 + I, B = B0/2.
# The goal box [-0.05, 0.05] x [-0.05, -0.04] lies inside no cell of this partition, so the
# goal is labelled as DynAbs does: every cell overlapping it (OPTIMISTIC, flagged).
name: dynabs_shuttle
seed: 0
horizon: 16
method: stp
system:
  A:
    - [1.0003155000000001, 0, 9.9993, 0.2050195]
    - [4.31e-06, 1, -0.20502, 9.9972]
    - [3.15e-05, 0, 0.999895, 0.020501]
    - [-6.45e-07, 0, -0.0205, 0.9995795000000001]
  B:
    - [0.3333215, 0.004556]
    - [-0.004555, 0.3332865]
    - [0.33331, 0.0006835]
    - [-0.000685, 0.33324]
  lump: 2
  state_names: ["x [km]", "y [km]", "vx [km/s]", "vy [km/s]"]   # relative to the target (SReachTools CWH)
domain:
  lower: [-1, -1, -0.02, -0.02]
  upper: [1, 0, 0.02, 0.02]
partition:
  cells: [20, 10, 4, 4]
inputs:
  lower: [-0.1, -0.1]
  upper: [0.1, 0.1]
goal:
  - {lower: [-0.05, -0.05, -0.02, -0.02], upper: [0.05, -0.04, 0.02, 0.02]}
unsafe:
  - {lower: [-1, -0.2, -0.02, -0.02], upper: [-0.1, 0, 0.02, 0.02]}
  - {lower: [-1, -0.3, -0.02, -0.02], upper: [-0.2, -0.2, 0.02, 0.02]}
  - {lower: [-1, -0.4, -0.02, -0.02], upper: [-0.3, -0.3, 0.02, 0.02]}
  - {lower: [-1, -0.5, -0.02, -0.02], upper: [-0.4, -0.4, 0.02, 0.02]}
  - {lower: [-1, -0.6, -0.02, -0.02], upper: [-0.5, -0.5, 0.02, 0.02]}
  - {lower: [-1, -0.7, -0.02, -0.02], upper: [-0.6, -0.6, 0.02, 0.02]}
  - {lower: [-1, -0.8, -0.02, -0.02], upper: [-0.7, -0.7, 0.02, 0.02]}
  - {lower: [-1, -0.9, -0.02, -0.02], upper: [-0.8, -0.8, 0.02, 0.02]}
  - {lower: [-1, -1, -0.02, -0.02], upper: [-0.9, -0.9, 0.02, 0.02]}
  - {lower: [0.1, -0.2, -0.02, -0.02], upper: [1, 0, 0.02, 0.02]}
  - {lower: [0.2, -0.3, -0.02, -0.02], upper: [1, -0.2, 0.02, 0.02]}
  - {lower: [0.3, -0.4, -0.02, -0.02], upper: [1, -0.3, 0.02, 0.02]}
  - {lower: [0.4, -0.5, -0.02, -0.02], upper: [1, -0.4, 0.02, 0.02]}
  - {lower: [0.5, -0.6, -0.02, -0.02], upper: [1, -0.5, 0.02, 0.02]}
  - {lower: [0.6, -0.7, -0.02, -0.02], upper: [1, -0.6, 0.02, 0.02]}
  - {lower: [0.7, -0.8, -0.02, -0.02], upper: [1, -0.7, 0.02, 0.02]}
  - {lower: [0.8, -0.9, -0.02, -0.02], upper: [1, -0.8, 0.02, 0.02]}
  - {lower: [0.9, -1, -0.02, -0.02], upper: [1, -0.9, 0.02, 0.02]}
noise:
  generator: gaussian
  mean: [0, 0, 0, 0]
  cov:
    - [0.0001, 0, 0, 0]
    - [0, 0.0001, 0, 0]
    - [0, 0, 5.0e-08, 0]
    - [0, 0, 0, 5.0e-08]
  count: 1600
  seed: 1
confidence:
  # DynAbs's value is 0.01 (alpha_union 0.16: weak here): benchmarks/suite.py runs it for the
  # side-by-side figures; 1e-5 gives alpha_union below 0.01 at this partition.
  beta: 1.0e-5
targets:
  shapes: [[2, 1, 1, 1], [1, 2, 1, 1], [1, 1, 2, 1], [1, 1, 1, 2]]   # MTP: pairs of cells adjacent along each axis, plus single cells
  singletons: true
unseen:
  rule: window
  window: [[-1, 1], [-1, 1], [0, 0], [0, 0]]   # +-4 sigma of the lumped noise, in cells
labelling:
  goal: overlap
