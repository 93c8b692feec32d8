#!/usr/bin/env bash
# FEDG's learning check on music_single (issue 15): two-step SD3 with and without FEDG
# (experiment=fedg_check/music_single, 100k frames), one run after the other, each continued with resume=
# if interrupted; every finished run evaluated on 32 episodes; reports of the return and
# notes_played (recipes/queue.sh does the work).
#   docs/results/music_fedg/run.sh
#   RUNS="music_single:two_step_sd3:0:fedg_on:fedg=on" docs/results/music_fedg/run.sh
# Runs go to outputs/music_fedg/music_single/fedg_<on|off>/seed<k>; their small files are kept in
# docs/results/music_fedg/runs/, which the reports (docs/results/music_fedg/music_single/) read.
set -euo pipefail
DEFAULT_RUNS="
music_single:two_step_sd3:0:fedg_on:fedg=on music_single:two_step_sd3:0:fedg_off:fedg=off
music_single:two_step_sd3:1:fedg_on:fedg=on music_single:two_step_sd3:1:fedg_off:fedg=off
music_single:two_step_sd3:2:fedg_on:fedg=on music_single:two_step_sd3:2:fedg_off:fedg=off
"
EXPERIMENT=fedg_check ROOT=${ROOT:-outputs/music_fedg} KEPT=docs/results/music_fedg/runs \
REPORTS=docs/results/music_fedg EPISODES=32 METRICS="eval/return eval/metrics/notes_played" \
RUNS=${RUNS:-$DEFAULT_RUNS} exec "$(dirname "$0")/../../../recipes/queue.sh"
