# A 30 % payload unknown to the controller (issue 14, item 4): the plant's centre stack carries
# 0.3 m_L = 1.126 kg more (mass_body 1.251 -> 2.377 kg, a point mass at the body centre, so the
# inertias stay), the controller keeps config/paduav.yaml's model. Without integral action the
# hover sags dm g / (m_L k_p) = 2.46 m. Target: the final (last 2 s) position error <= 0.1 m.
# Format: docs/campaigns.md. Units SI.
campaign: payload
description: plant mass_body + 0.3 m_L (2.377 kg) unknown to the controller, paper conditions otherwise
interval: wilson
runs: 30
seed: 2000
target: 0.95
metrics:
  final_window: 2.0               # s
criteria:
  diverged: false
  final_position_error: {max: 0.1}       # m
  final_x_axis_error_deg: {max: 5.0}     # deg
parameters:
  plant.vehicle.mass_body: 2.3769        # kg = 1.251 + 0.3 * 3.753
groups:
  - {name: hover, scenario: hover, duration: 20.0}
  - {name: case1, scenario: case1}
  - {name: case2, scenario: case2}
