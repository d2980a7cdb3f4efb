# DynAbs (LAVA-LAB/DynAbs, commit 617cc96) AAAI23 benchmark `anaesthesia_delivery` 25 x 40
# x 40: three-compartment drug concentration model, one infusion input. Sources
# (benchmarks/dynabs_aaai23/FACTS.md): models/AAAI23_models.py class anaesthesia_delivery
# (A, B as given, tau = 1: A = I + tau (A - I), B = tau B; w_cov = 1e-3 I), models/
# AAAI23_specifications.py anaesthesia_delivery_spec (partition, u limits, target set
# size +- 1.4 cell widths), run_experiments_AAAI23.sh line 31 (--drug_partition
# [25,40,40], 20000 samples). Spec: 'avoid' with no critical set = stay in the partition.
# Horizon 20 = the spec's end_time (the script passes no --timebound: unbounded, which
# certifies 0; DynAbs also run with --timebound 20, run anaesthesia_25x40x40_T20 in
# benchmarks/dynabs_aaai23/measured.json). No parameter uncertainty.
# Not carried over: DynAbs puts target points only at the centres of the inner
# 23 x 38 x 38 cells (targets.boundary = partition +- 1.5 widths, number - 2); here every
# cell centre is a reference point.
name: dynabs_aaai23_anaesthesia_25x40x40
seed: 0
horizon: 20
method: stp
system:
  A:
    - [0.8192, 0.03412, 0.01265]
    - [0.01646, 0.9822, 0.0001]
    - [0.0009, 2.0e-05, 0.9989]
  B:
    - [0.01883]
    - [0.005]
    - [0.003]
  lump: 1   # DynAbs's lump = 1: no lumping (the model is under-actuated)
  state_names: ["compartment 1 concentration [model units]", "compartment 2 concentration [model units]", "compartment 3 concentration [model units]"]
  target_size: [0.56, 0.7, 0.7]   # full width per axis of DynAbs's target set (target_set_size)
domain:
  lower: [1, 0, 0]
  upper: [6, 10, 10]
partition:
  cells: [25, 40, 40]
inputs:
  lower: [-10]
  upper: [40]
unsafe: []   # DynAbs: critical = None; leaving the partition is the failure (the sink)
noise:
  generator: gaussian
  mean: [0, 0, 0]
  cov:
    - [0.001, 0, 0]
    - [0, 0.001, 0]
    - [0, 0, 0.001]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-08   # DynAbs's --confidence default (per interval)
labelling:
  goal: inner
spec:
  type: safety
simulate:
  model: nominal
  starts: 200
  runs: 1000
