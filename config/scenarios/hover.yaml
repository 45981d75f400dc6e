# Hover at the level attitude (sanity scenario). SI units; keys ending in _deg are degrees.
name: hover
duration: 10.0                    # s
initial:
  p: [0.0, 0.0, 1.0]              # m
reference:
  position: {type: hold, p: [0.0, 0.0, 1.0]}
  pitch: {type: constant, value_deg: 0.0}
  yaw: {type: constant, value_deg: 0.0}
