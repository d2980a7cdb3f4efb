# Inverted pendulum swung back to upright with a torque limit: the textbook model
# theta'' = (g / l) sin(theta) - b / (m l^2) theta' + u / (m l^2) (e.g. Astrom & Murray,
# "Feedback Systems", 2nd ed., the balance systems of ch. 2), parameters of our choosing:
# m = 1 kg, l = 1 m, g = 9.81 m/s^2, damping b = 0.1 N m s, torque |u| <= 5 N m, Euler steps of
# tau = 0.05 s. The holdable angle is asin(5 / 9.81) = 0.53 rad, so the domain is |theta| <= 0.5.
#
# x+ = f(x) + B u + w with the drift f of system.f (x1 = theta, x2 = theta'). The feedback
# cancels the linearization A at the upright position; the rest, tau (g / l)(sin x1 - x1), is
# enclosed per cell (interval arithmetic, outward rounding) and the PAC intervals hold for every
# mean in the enclosure. One input, no lumping: each action steers the mean into a target box
# (system.target_size) whose width along theta covers a cell's spread theta + tau theta' plus
# one cell (so a cell centre always lies in reach). Simulations run the true f.
name: pendulum
seed: 0
horizon: 40
method: stp
system:
  A: [[1, 0.05], [0.4905, 0.995]]   # [[1, tau], [tau g / l, 1 - tau b / (m l^2)]]
  B: [[0], [0.05]]                  # [[0], [tau / (m l^2)]]
  f: ["x1 + tau * x2", "x2 + tau * ((g / l) * sin(x1) - b / (m * l**2) * x2)"]
  constants: {tau: 0.05, g: 9.81, l: 1.0, m: 1.0, b: 0.1}
  target_size: [0.044, 0.01]
  state_names: ["angle [rad]", "angular velocity [rad/s]"]
domain:
  lower: [-0.5, -1]
  upper: [0.5, 1]
partition:
  cells: [50, 40]
inputs:
  lower: [-5]
  upper: [5]
goal:
  - {lower: [-0.1, -0.2], upper: [0.1, 0.2]}
unsafe: []
noise:
  generator: gaussian
  mean: [0, 0]
  cov: [[4.0e-6, 0], [0, 1.0e-4]]   # per-step std 0.002 rad and 0.01 rad/s
  count: 20000
  seed: 1
confidence:
  beta: 1.0e-8
unseen:
  rule: window
  pilot: 1000
  margin: 1
simulate:
  starts: 40
  runs: 200
  delta: 1.0e-6
