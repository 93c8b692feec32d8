#!/usr/bin/env bash
# FEDG's learning check (issue 14): two-step SD3 on balance_ball and balance_double_ball with and
# without FEDG (experiment=fedg_check/<task>), one run after the other, each continued with
# resume= if interrupted; every finished run evaluated on 32 episodes; reports of return and keep
# time (recipes/queue.sh does the work).
#   docs/results/balance_fedg/run.sh
#   RUNS="balance_ball:two_step_sd3:0:fedg_on:fedg=on" docs/results/balance_fedg/run.sh
# Runs go to outputs/balance_fedg/<task>/fedg_<on|off>/seed<k>; their small files are kept in
# docs/results/balance_fedg/runs/, which the reports (docs/results/balance_fedg/<task>/) read.
set -euo pipefail
DEFAULT_RUNS="
balance_ball:two_step_sd3:0:fedg_on:fedg=on balance_ball:two_step_sd3:0:fedg_off:fedg=off
balance_double_ball:two_step_sd3:0:fedg_on:fedg=on balance_double_ball:two_step_sd3:0:fedg_off:fedg=off
balance_ball:two_step_sd3:1:fedg_on:fedg=on balance_ball:two_step_sd3:1:fedg_off:fedg=off
balance_double_ball:two_step_sd3:1:fedg_on:fedg=on balance_double_ball:two_step_sd3:1:fedg_off:fedg=off
balance_ball:two_step_sd3:2:fedg_on:fedg=on balance_ball:two_step_sd3:2:fedg_off:fedg=off
balance_double_ball:two_step_sd3:2:fedg_on:fedg=on balance_double_ball:two_step_sd3:2:fedg_off:fedg=off
"
EXPERIMENT=fedg_check ROOT=${ROOT:-outputs/balance_fedg} KEPT=docs/results/balance_fedg/runs \
REPORTS=docs/results/balance_fedg EPISODES=32 METRICS="eval/return eval/metrics/keep_time" \
RUNS=${RUNS:-$DEFAULT_RUNS} exec "$(dirname "$0")/../../../recipes/queue.sh"
