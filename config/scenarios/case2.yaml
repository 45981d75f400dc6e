# Simulation case 2 (paper Section 5.2): circular position tracking.
# Same pitch and yaw commands as case 1 while the body centre follows a horizontal circle.
# The paper does not state the circle's size; radius 1 m, period 20 s (0.31 m/s) is used, with a
# 4 s smooth spin-up of the phase rate so the reference starts at rest at centre + (r, 0, 0).
# Plain YAML read by paduav_sim.scenario, format in docs/scenarios.md. SI units; keys ending in
# _deg are degrees.
name: case2
duration: 30.0                    # s
initial:
  p: [1.0, 0.0, 1.0]              # m, = the circle's start point
  roll_deg: 0.0
  pitch_deg: 0.0
  yaw_deg: 0.0
  beta_deg: [0.0, 0.0]
reference:
  position: {type: circle, center: [0.0, 0.0, 1.0], radius: 1.0, period: 20.0, t0: 0.0,
             spinup: 4.0}         # m, m, s, s, s
  pitch:                          # as case 1
    type: segments
    start_deg: 0.0
    segments:
      - {type: hold, duration: 2.0}               # s
      - {type: step, duration: 8.0, to_deg: 90.0}  # s, deg
  yaw: {type: constant, value_deg: 0.0}
