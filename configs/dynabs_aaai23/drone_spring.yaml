# DynAbs (LAVA-LAB/DynAbs, commit 617cc96) AAAI23 benchmark `drone` --drone_spring:
# the longitudinal drone with the spring, no parameter uncertainty (nominal model known).
# Sources (benchmarks/dynabs_aaai23/FACTS.md):
# models/AAAI23_models.py class drone (tau = 1, set_A / set_B, w_cov), models/
# AAAI23_specifications.py drone_spec (partition, targets, goal, u limits, target set
# size), run_experiments_AAAI23.sh lines 8-11 (20000 samples; no --timebound: DynAbs
# runs the unbounded property F "reached"; drone_spec's end_time = 12 is not used).
# Nominal model mass 1.0, spring 0.5: A = [[1, tau], [-tau k/m, 1 - tau 0.05/m]],
# B = [[tau^2/(2m)], [tau/m]]; numbers recomputed with numpy.
# Not carried over: DynAbs's extra action to the point (11, 0) with target set
# [-1.5, 1.5] x [-6, 6] (targets.extra; no config key), and its sample clustering
# (radius 0.01: with covariance 1e-7 I all 20000 samples fall in one cluster).
# Goal [8, 14] x [-14, 14] is clipped to the partition's velocity range [-10, 10].
name: dynabs_aaai23_drone_spring
seed: 0
horizon: inf
method: stp
system:
  A:
    - [1, 1]
    - [-0.5, 0.95]
  B:
    - [0.5]
    - [1]
  lump: 1   # DynAbs's lump = 1: no lumping (the model is under-actuated)
  state_names: ["position [m]", "velocity [m/s]"]
  target_size: [2.4, 2.4]   # full width per axis of DynAbs's target set (target_set_size)
domain:
  lower: [-10, -10]
  upper: [14, 10]
partition:
  cells: [24, 20]
inputs:
  lower: [-5]
  upper: [5]
goal:
  - {lower: [8, -10], upper: [14, 10]}
unsafe: []   # DynAbs: critical = None; leaving the partition is the failure (the sink)
noise:
  generator: gaussian
  mean: [0, 0]
  cov:
    - [1.0e-07, 0]
    - [0, 1.0e-07]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-08   # DynAbs's --confidence default (per interval)
labelling:
  goal: inner
spec:
  type: reach_avoid
simulate:
  model: nominal
  starts: centres
  runs: 100
