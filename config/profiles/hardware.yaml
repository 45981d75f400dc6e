# The controller extensions beyond the paper, for real hardware (docs/conventions.md "Beyond the
# paper"): a partial parameter file merged over config/paduav.yaml
# (`scenario ... --config config/profiles/hardware.yaml`, `campaign ... --config ...`,
# `stack ... --config ...`). config/paduav.yaml ships these values; the profile names them, so
# that a run says it flies them whatever the shipped file holds. Every runner implements them:
# the headless chain and the node stack (docs/node_stack.md, "Extensions beyond the paper").
/**:
  ros__parameters:
    control:
      integral_gain: 0.4          # 1/s^3, k_i of the position integral (Routh bound 1.11 with a
                                  # 30 % heavier plant)
      force_management: true      # force projected onto the measured body x-z plane, tapered
      thrust_projection: true     # thrust times max(0, cos(beta - beta_d)) per subplane
