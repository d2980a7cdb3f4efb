# DynAbs (LAVA-LAB/DynAbs, commit 617cc96) AAAI23 benchmark `building_temp`
# 35 x 45, with parameter uncertainty: a
# one-zone building (zone and radiator temperature, supply-air temperature input).
# Sources (benchmarks/dynabs_aaai23/FACTS.md): models/AAAI23_models.py class
# building_temp (Forward Euler, tau = 20 min, of the BAS one-zone model with the
# parameters of core/BAS/parameters.py and boiler temperature 55; w_cov = 0.1 diag(
# Tz sigma, rw sigma)), models/AAAI23_specifications.py building_temp_spec
# (partition, u limits), run_experiments_AAAI23.sh line 25 (--bld_partition
# [35,45] --bld_target_size [[-0.1, 0.1], [-0.3, 0.3]] --bld_par_uncertainty,
# 20000 samples). Spec: DynAbs's 'avoid' with no critical set = stay in the
# partition. Horizon 15 = building_temp_spec's end_time: the script passes no
# --timebound, so DynAbs checks the unbounded F "failed", which certifies 0 in every
# cell (measured); DynAbs was also run with --timebound 15 (run *_T15 in
# benchmarks/dynabs_aaai23/measured.json). Target points: every cell centre.
# Uncertainty: radiator power Prad x 0.8 and x 1.2 (A_set; B_set = B twice), and
# Q_uncertain = +- (tau / (4 Rn Cz)) * 5 on the zone temperature.
name: dynabs_aaai23_building_par_35x45
seed: 0
horizon: 15
method: stp
system:
  A:
    - [0.8426832739283586, 0.0077639299460600985]
    - [0.0178, 0.9500333333333333]
  B:
    - [0.07789809712546963]
    - [0]
  q: [1.2804717480317105, 1.7691666666666666]
  lump: 1   # DynAbs's lump = 1: no lumping (the model is under-actuated)
  state_names: ["zone temperature [°C]", "radiator temperature [°C]"]
  models:   # vertex models (DynAbs's A_set / B_set); omitted = nominal
    # radiator power x 0.8 (B and q nominal)
    - A:
        - [0.8442360599175707, 0.006211143956848079]
        - [0.0178, 0.9500333333333333]
    # radiator power x 1.2 (B and q nominal)
    - A:
        - [0.8411304879391466, 0.009316715935272116]
        - [0.0178, 0.9500333333333333]
  q_uncertain: {lower: [-0.08956837375013957, 0], upper: [0.08956837375013957, 0]}   # DynAbs's Q_uncertain min / max
  target_size: [0.2, 0.6]   # full width per axis of DynAbs's target set (target_set_size)
domain:
  lower: [18.5, 39]
  upper: [23.5, 46]
partition:
  cells: [35, 45]
inputs:
  lower: [15]
  upper: [30]
unsafe: []   # DynAbs: critical = None; leaving the partition is the failure (the sink)
noise:
  generator: gaussian
  mean: [0, 0]
  cov:
    - [0.002, 0]
    - [0, 0.010000000000000002]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-08   # DynAbs's --confidence default (per interval)
labelling:
  goal: inner
spec:
  type: safety
simulate:
  model: random
  starts: 200
  runs: 1000
