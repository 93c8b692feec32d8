#!/usr/bin/env bash
# The CPU-scale results of issue 12: 500k-frame runs (experiment=cpu_500k/<task>), one after the
# other, each continued with resume= if an earlier call was interrupted; then the report.
#   docs/results/cpu_500k/run.sh                 # every run below (hours: 30-60 min each on 2 cores)
#   RUNS="squeeze_double_walls:two_step_sd3:0" docs/results/cpu_500k/run.sh
# Runs go to outputs/cpu_500k/<task>/<algo>/seed<k>. A finished, evaluated run's small files (config,
# CSV logs, summary, 64-episode evaluation, curve; no checkpoints or replay) are copied to
# docs/results/cpu_500k/runs/<task>/<algo>/seed<k>, which the reports (docs/results/cpu_500k/<task>/)
# read: results survive a machine that keeps only the checkout, and a run found there is not redone.
set -euo pipefail
cd "$(dirname "$0")/../../.."
ROOT=${ROOT:-outputs/cpu_500k}
KEPT=docs/results/cpu_500k/runs
DEFAULT_RUNS="
squeeze_double_walls:two_step_sd3:0 scoop_balls:two_step_sd3:0
squeeze_double_walls:td3:0 scoop_balls:td3:0 scoop_balls:sd3:0
squeeze_double_walls:two_step_sd3:1 scoop_balls:two_step_sd3:1
squeeze_double_walls:td3:1 scoop_balls:td3:1 scoop_balls:sd3:1
squeeze_double_walls:two_step_sd3:2 scoop_balls:two_step_sd3:2
squeeze_double_walls:td3:2 scoop_balls:td3:2 scoop_balls:sd3:2
squeeze_single_wall:two_step_sd3:0 squeeze_target_balls:two_step_sd3:0 scoop_target_balls:two_step_sd3:0
"
for spec in ${RUNS:-$DEFAULT_RUNS}; do
  IFS=: read -r task algo seed <<< "$spec"
  dir="$ROOT/$task/$algo/seed$seed"
  kept="$KEPT/$task/$algo/seed$seed"
  if [ -f "$kept/evaluation/results.json" ]; then
    echo "== $spec: kept in $kept"
    continue
  elif [ -f "$dir/summary.json" ] && python -c "import json,sys; s=json.load(open('$dir/summary.json')); sys.exit(0 if s['frames'] >= s['total_frames'] and not s['interrupted'] else 1)"; then
    echo "== $spec: done"
  elif [ -d "$dir/checkpoints" ]; then
    echo "== $spec: resuming"
    python recipes/train.py resume="$dir" progress_bar=false
  else
    echo "== $spec: starting"
    python recipes/train.py experiment="cpu_500k/$task" algo="$algo" seed="$seed" run_dir="$dir" progress_bar=false
  fi
  if [ ! -f "$dir/evaluation/results.json" ]; then  # 64 episodes, the protocol of the shipped baselines
    python recipes/evaluate.py checkpoint="$dir" episodes=64 video=false out_dir="$dir/evaluation"
  fi
  mkdir -p "$kept"
  (cd "$dir" && tar --exclude=checkpoints --exclude=replay --exclude=videos --exclude=.lock -cf - .) | (cd "$kept" && tar -xf -)
done
for task in $(for spec in ${RUNS:-$DEFAULT_RUNS}; do echo "${spec%%:*}"; done | sort -u); do
  python recipes/report.py "runs=[$KEPT/$task/*/seed*]" out_dir="docs/results/cpu_500k/$task"
done
