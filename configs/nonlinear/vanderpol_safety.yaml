# Van der Pol oscillator kept inside a box its free limit cycle leaves: x1'' = mu (1 - x1^2) x1'
# - x1 + u with mu = 1 (the classic relaxation oscillator; its limit cycle reaches |x1| = 2.0,
# |x1'| = 2.7), Euler steps of tau = 0.1 s, input |u| <= 5, task: stay in [-2, 2]^2 for 20
# steps (2 s; leaving the domain is the failure). Parameters of our choosing.
#
# x+ = f(x) + B u + w (system.f). The feedback cancels the linearization A at the origin; the
# rest, -tau mu x1^2 x2, is enclosed per cell and the intervals hold for every mean in it. One
# input, no lumping: target boxes (system.target_size) as in pendulum.yaml. Simulations run the
# true f.
name: vanderpol_safety
seed: 0
horizon: 20
method: stp
system:
  A: [[1, 0.1], [-0.1, 1.1]]   # [[1, tau], [-tau, 1 + tau mu]]
  B: [[0], [0.1]]              # [[0], [tau]]
  f: ["x1 + tau * x2", "x2 + tau * (mu * (1 - x1**2) * x2 - x1)"]
  constants: {tau: 0.1, mu: 1.0}
  target_size: [0.22, 0.02]
  state_names: ["position x1 [-]", "velocity x2 [-]"]   # dimensionless
domain:
  lower: [-2, -2]
  upper: [2, 2]
partition:
  cells: [40, 40]
inputs:
  lower: [-5]
  upper: [5]
unsafe: []
noise:
  generator: gaussian
  mean: [0, 0]
  cov: [[1.0e-4, 0], [0, 1.0e-4]]
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-8
unseen:
  rule: window
  pilot: 1000
  margin: 1
spec:
  type: safety
simulate:
  starts: 40
  runs: 200
  delta: 1.0e-6
