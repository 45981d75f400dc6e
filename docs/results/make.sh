#!/usr/bin/env bash
# Regenerate the README's result figures and summaries (headless runner, seed 0, paper
# conditions: delays, noise, disturbance; the paper's controller, config/profiles/paper.yaml).
# Run after scripts/build.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
source scripts/lib/env.sh
for run in case1:singularity_free case1:baseline case2:singularity_free case2:baseline; do
  scn=${run%%:*}; ctl=${run##*:}
  dir=docs/results/${scn}_${ctl}
  ros2_run paduav_sim scenario --scenario "$scn" --controller "$ctl" --seed 0 --out "$dir" \
    --config config/profiles/paper.yaml > /dev/null || [ "$ctl" = baseline ]  # exit 3: diverged
  rm -f "$dir/trajectory.csv"   # large; `scenario` writes it again on demand
done
