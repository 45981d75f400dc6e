# Large initial attitude errors (issue 14, item 4): hover at (0, 0, 1) m from a tilted or
# inverted start, with body rates up to 3 rad/s (each axis uniform in +-1.7 rad/s, so the norm
# is at most 2.95 rad/s), paper conditions otherwise. Recovered = the attitude error to the
# controller's desired attitude R_0,d stays below 5 deg from the recovery time on; the ball is
# the max position error over the run. Targets: up to 60 deg within 3 s and a 1 m ball, up to
# 90 deg within a 2 m ball (3 s), inverted within 5 s and 3 m. Format: docs/campaigns.md.
campaign: initial_errors
description: hover from tilted (up to 60 and 90 deg) and inverted starts with rates up to 3 rad/s
interval: wilson
scenario: hover
duration: 10.0                    # s
runs: 100
seed: 3000
target: 0.95
metrics:
  final_window: 2.0               # s
  recovery_attitude_bound_deg: 5.0  # deg, "recovered" bound of recovery_time
parameters:
  initial.omega: {uniform: [-1.7, 1.7]}    # rad/s per body axis
  # (no yaw draw: the reference yaw is 0, so an initial yaw is an attitude error too)
criteria:
  diverged: false
  recovery_time: {max: 3.0}              # s
  max_position_error: {max: 1.0}         # m
groups:
  - name: tilt60_roll
    parameters: {initial.roll_deg: {uniform: [-60.0, 60.0]}}
  - name: tilt60_pitch
    parameters: {initial.pitch_deg: {uniform: [-60.0, 60.0]}}
  - name: tilt60_both               # roll and pitch together: tilt up to about 59 deg
    parameters:
      initial.roll_deg: {uniform: [-42.0, 42.0]}
      initial.pitch_deg: {uniform: [-42.0, 42.0]}
  - name: tilt90
    parameters:
      initial.roll_deg: {uniform: [-90.0, 90.0]}
      initial.pitch_deg: {uniform: [-30.0, 30.0]}
    criteria:
      max_position_error: {max: 2.0}
  - name: inverted
    parameters:
      initial.roll_deg: {uniform: [150.0, 210.0]}
      initial.pitch_deg: {uniform: [-30.0, 30.0]}
    criteria:
      recovery_time: {max: 5.0}
      max_position_error: {max: 3.0}
