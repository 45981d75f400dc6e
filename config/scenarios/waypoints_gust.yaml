# Example: a waypoint trajectory through position, pitch and yaw, a 1-cosine gust, and a plant
# heavier than the controller's model (format: docs/scenarios.md).
# The controller keeps config/paduav.yaml's Table 1 model (m_b = 1.251 kg); the simulated
# vehicle carries 0.15 kg more in its centre (a payload) with a matching inertia, and slower
# rotors. Without an integral term the position loop sags by about
# 0.15 kg * 9.81 m/s^2 / (m_L k_p) = 0.33 m at hover, so this case raises k_p and k_v through
# the scenario's own params: block (merged over config/paduav.yaml, for the controller and,
# since plant: does not set them, for nothing else).
name: waypoints_gust
duration: 24.0                    # s
initial:
  p: [0.0, 0.0, 1.0]              # m, world ENU; at rest, level
reference:
  waypoints:
    method: minimum_snap          # degree-7 polynomials, at rest at both ends
    t0: 1.0                       # s, time of the first waypoint (held before)
    max_velocity: 0.6             # m/s, |v| limit
    max_acceleration: 0.8         # m/s^2, |a| limit
    max_angular_rate_deg: 20.0    # deg/s, pitch and yaw rate limit
    max_angular_acceleration_deg: 20.0  # deg/s^2
    points:
      - {p: [0.0, 0.0, 1.0], pitch_deg: 0.0, yaw_deg: 0.0}
      - {p: [1.0, 0.0, 1.5], pitch_deg: 45.0, yaw_deg: 0.0}
      - {p: [1.0, 1.0, 1.5], pitch_deg: 90.0, yaw_deg: 30.0}
      - {p: [0.0, 1.0, 1.0], pitch_deg: 90.0, yaw_deg: 60.0}
params:                           # the controller's parameters (over config/paduav.yaml)
  gains: {k_p: 2.0, k_v: 2.0}     # 1/s^2, 1/s
plant:                            # the true vehicle (over the controller's model)
  vehicle:
    mass_body: 1.401              # kg (model: 1.251)
    inertia_body: [0.0215, 0.0235, 0.0437]  # kg m^2 (model: [0.019, 0.021, 0.039])
  rotor_time_constant: 0.02       # s (model: 0, the paper's ideal rotors)
events:
  - {type: gust, shape: one_cosine, t0: 12.0, duration: 2.0, force: [2.0, -1.0, 0.0]}  # s, s, N
