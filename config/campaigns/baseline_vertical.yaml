# The comparison (issue 14, item 4): the conventional ZYX baseline on the two cases, which
# pitch to the vertical, under config/paduav.yaml as shipped. It is expected to keep failing
# (it diverges as the pitch reaches 90 deg, as the paper reports for its earlier controller),
# while nominal.yaml's singularity-free runs of the same seeds succeed. Same criteria as
# nominal.yaml; no target. Format: docs/campaigns.md.
campaign: baseline_vertical
description: baseline (ZYX) controller through the vertical, seeds 0-29
interval: wilson
controller: baseline
runs: 30
seed: 0
metrics:
  final_window: 2.0               # s
criteria:
  diverged: false
  final_position_error: {max: 0.1}       # m
  final_x_axis_error_deg: {max: 5.0}     # deg
groups:
  - {name: case1_baseline, scenario: case1}
  - {name: case2_baseline, scenario: case2}
