# Stressed envelope (issue 14, item 4): delays and measurement noise up to twice the paper's,
# a rotor lag up to 50 ms, a Gaussian force disturbance up to 1 N std, and the plant's masses
# (+-10 %) and each principal inertia (+-20 %) off the controller's model. Target: >= 95 % of
# 100 runs of each case end with final (last 2 s) body-x error <= 5 deg, position error
# <= 0.1 m, no divergence. Format: docs/campaigns.md. Units SI; keys ending in _deg are degrees.
#
# params.* go into the scenario's params: block (the controller's model, and the delays, noise
# and disturbance of the simulated world, effects the controller does not model); plant.* into
# its plant: block (docs/scenarios.md: the plant's truth only), so the controller keeps
# config/paduav.yaml's vehicle. Each path has its own draw per run.
campaign: stressed
description: delays and noise 1-2x, rotor lag 0-50 ms, force noise 0.3-1 N, mass +-10 %, inertia +-20 % unknown
interval: wilson
runs: 100
seed: 1000
target: 0.95
metrics:
  final_window: 2.0               # s
criteria:
  diverged: false
  final_position_error: {max: 0.1}       # m
  final_x_axis_error_deg: {max: 5.0}     # deg
parameters:
  # transport delays, each stream 1-2x the paper's (0.02 s position/velocity, 0.01 s others)
  params.delays.position: {scale: {uniform: [1.0, 2.0]}}
  params.delays.velocity: {scale: {uniform: [1.0, 2.0]}}
  params.delays.attitude: {scale: {uniform: [1.0, 2.0]}}
  params.delays.angular_velocity: {scale: {uniform: [1.0, 2.0]}}
  params.delays.joint_angle: {scale: {uniform: [1.0, 2.0]}}
  params.delays.joint_rate: {scale: {uniform: [1.0, 2.0]}}
  # measurement noise standard deviations, each stream 1-2x config/paduav.yaml's
  params.noise.position: {scale: {uniform: [1.0, 2.0]}}
  params.noise.velocity: {scale: {uniform: [1.0, 2.0]}}
  params.noise.attitude_deg: {scale: {uniform: [1.0, 2.0]}}
  params.noise.angular_velocity: {scale: {uniform: [1.0, 2.0]}}
  params.noise.joint_angle_deg: {scale: {uniform: [1.0, 2.0]}}
  params.noise.joint_rate: {scale: {uniform: [1.0, 2.0]}}
  params.disturbance.force_std: {uniform: [0.3, 1.0]}        # N per world axis
  plant.rotor_time_constant: {uniform: [0.0, 0.05]}          # s, first-order thrust/torque lag
  plant.vehicle.mass_body: {scale: {uniform: [0.9, 1.1]}}
  plant.vehicle.mass_subplane: {scale: {uniform: [0.9, 1.1]}}
  plant.vehicle.inertia_body: {scale: {uniform: [0.8, 1.2]}}       # each axis its own factor
  plant.vehicle.inertia_subplane: {scale: {uniform: [0.8, 1.2]}}
groups:
  - {name: case1, scenario: case1}
  - {name: case2, scenario: case2}
