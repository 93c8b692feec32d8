#!/usr/bin/env bash
# FEDG's learning check on transport_x (issue 15): two-step SD3 with and without FEDG
# (experiment=fedg_check/transport_x, 100k frames), one run after the other, each continued with resume=
# if interrupted; every finished run evaluated on 32 episodes; reports of the return and
# targets_reached (recipes/queue.sh does the work).
#   docs/results/transport_fedg/run.sh
#   RUNS="transport_x:two_step_sd3:0:fedg_on:fedg=on" docs/results/transport_fedg/run.sh
# Runs go to outputs/transport_fedg/transport_x/fedg_<on|off>/seed<k>; their small files are kept in
# docs/results/transport_fedg/runs/, which the reports (docs/results/transport_fedg/transport_x/) read.
set -euo pipefail
DEFAULT_RUNS="
transport_x:two_step_sd3:0:fedg_on:fedg=on transport_x:two_step_sd3:0:fedg_off:fedg=off
transport_x:two_step_sd3:1:fedg_on:fedg=on transport_x:two_step_sd3:1:fedg_off:fedg=off
transport_x:two_step_sd3:2:fedg_on:fedg=on transport_x:two_step_sd3:2:fedg_off:fedg=off
"
EXPERIMENT=fedg_check ROOT=${ROOT:-outputs/transport_fedg} KEPT=docs/results/transport_fedg/runs \
REPORTS=docs/results/transport_fedg EPISODES=32 METRICS="eval/return eval/metrics/targets_reached" \
RUNS=${RUNS:-$DEFAULT_RUNS} exec "$(dirname "$0")/../../../recipes/queue.sh"
