#!/usr/bin/env bash
# The CPU-scale results of issue 12: 500k-frame runs (experiment=cpu_500k/<task>), one after the
# other, each continued with resume= if an earlier call was interrupted; then the report
# (recipes/queue.sh does the work).
#   docs/results/cpu_500k/run.sh                 # every run below (hours: 30-60 min each on 2 cores)
#   RUNS="squeeze_double_walls:two_step_sd3:0" docs/results/cpu_500k/run.sh
# Runs go to outputs/cpu_500k/<task>/<algo>/seed<k>; a finished, evaluated run's small files are
# copied to docs/results/cpu_500k/runs/<task>/<algo>/seed<k>, which the reports
# (docs/results/cpu_500k/<task>/) read.
set -euo pipefail
DEFAULT_RUNS="
squeeze_double_walls:two_step_sd3:0 scoop_balls:two_step_sd3:0
squeeze_double_walls:td3:0 scoop_balls:td3:0 scoop_balls:sd3:0
squeeze_double_walls:two_step_sd3:1 scoop_balls:two_step_sd3:1
squeeze_double_walls:td3:1 scoop_balls:td3:1 scoop_balls:sd3:1
squeeze_double_walls:two_step_sd3:2 scoop_balls:two_step_sd3:2
squeeze_double_walls:td3:2 scoop_balls:td3:2 scoop_balls:sd3:2
squeeze_single_wall:two_step_sd3:0 squeeze_target_balls:two_step_sd3:0 scoop_target_balls:two_step_sd3:0
"
EXPERIMENT=cpu_500k ROOT=${ROOT:-outputs/cpu_500k} KEPT=docs/results/cpu_500k/runs \
REPORTS=docs/results/cpu_500k EPISODES=64 RUNS=${RUNS:-$DEFAULT_RUNS} \
  exec "$(dirname "$0")/../../../recipes/queue.sh"
