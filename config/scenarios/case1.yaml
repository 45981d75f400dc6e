# Simulation case 1 (paper Section 5.1): singularity-free capability.
# The body pitches from 0 to pi/2 (vertical: body x down, subplane 1 below, subplane 2 above)
# by a quintic smooth step and holds there, while the position holds.
# Plain YAML read by paduav_sim.scenario (not a ROS parameter file), format in docs/scenarios.md.
# SI units; keys ending in _deg are degrees, converted on load.
name: case1
duration: 25.0                    # s, simulated time
initial:                          # initial true state (at rest)
  p: [0.0, 0.0, 1.0]              # m, world ENU
  roll_deg: 0.0
  pitch_deg: 0.0
  yaw_deg: 0.0
  beta_deg: [0.0, 0.0]            # joint angles beta_1, beta_2
reference:
  position: {type: hold, p: [0.0, 0.0, 1.0]}   # m
  pitch:                          # quintic smooth step 0 -> 90 deg from t = 2 s over 8 s
    type: segments
    start_deg: 0.0
    segments:
      - {type: hold, duration: 2.0}               # s
      - {type: step, duration: 8.0, to_deg: 90.0}  # s, deg
  yaw: {type: constant, value_deg: 0.0}
