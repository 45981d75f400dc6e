# Nominal campaign (issue 14, item 4): config/paduav.yaml as shipped (the paper's delays, the
# configured noise and disturbance), 100 seeds of each case. Target: >= 99 % of the runs end
# within 0.1 m. Run: `ros2_run paduav_sim campaign nominal --workers 2`; format:
# docs/campaigns.md. Units SI; keys ending in _deg are degrees.
campaign: nominal
description: config/paduav.yaml as shipped, seeds 0-99 of case 1 and case 2
interval: wilson                  # 95 % Wilson score interval of each success rate
runs: 100                         # per group; run i has the simulation seed seed + i
seed: 0
target: 0.99                      # success rate asked for (issue 14)
metrics:
  final_window: 2.0               # s, the "final" metrics are the max over the last 2 s
criteria:                         # a run passes when it meets all of them
  diverged: false
  final_position_error: {max: 0.1}       # m
  final_x_axis_error_deg: {max: 5.0}     # deg
groups:
  - {name: case1, scenario: case1}
  - {name: case2, scenario: case2}
