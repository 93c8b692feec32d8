#!/usr/bin/env bash
# Train a list of runs one after the other, evaluate each finished run, keep its small files in the
# checkout and write one report per task. The result sets of docs/results/ call it (e.g.
# docs/results/cpu_500k/run.sh); a set is these variables:
#   EXPERIMENT  preset family: run <task> trains experiment=$EXPERIMENT/<task>
#   ROOT        where runs train (outputs/..., with checkpoints and replay)
#   KEPT        where a finished run's small files go (config, CSV logs, summary, evaluation, curve;
#               no checkpoints, replay or videos): results survive a machine that keeps only the
#               checkout, and a run found there is not redone
#   REPORTS     reports go to $REPORTS/<task>/ (recipes/report.py)
#   EPISODES    evaluation episodes of a finished run (recipes/evaluate.py, eval seed 12345)
#   METRICS     logged scalars to plot (default eval/return); the first goes to $REPORTS/<task>/,
#               every other one to $REPORTS/<task>/<metric with / as _>/
#   RUNS        the runs, "task:algo:seed[:label[:override,override...]]"; label (default: algo)
#               names the run directory $ROOT/<task>/<label>/seed<seed>, the overrides (Hydra,
#               comma-separated, no spaces) are added to the training command
# An interrupted run is continued with resume= (while its checkpoints exist); a finished one is
# only evaluated and kept.
set -euo pipefail
: "${EXPERIMENT:?}" "${ROOT:?}" "${KEPT:?}" "${REPORTS:?}" "${EPISODES:?}" "${RUNS:?}"
METRICS=${METRICS:-eval/return}
cd "$(dirname "$0")/.."

for spec in $RUNS; do
  IFS=: read -r task algo seed label overrides <<< "$spec"
  label=${label:-$algo}
  dir="$ROOT/$task/$label/seed$seed"
  kept="$KEPT/$task/$label/seed$seed"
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
    # shellcheck disable=SC2086  # the overrides are split on purpose
    python recipes/train.py experiment="$EXPERIMENT/$task" algo="$algo" seed="$seed" run_dir="$dir" \
      progress_bar=false ${overrides//,/ }
  fi
  if [ ! -f "$dir/evaluation/results.json" ]; then
    python recipes/evaluate.py checkpoint="$dir" episodes="$EPISODES" video=false out_dir="$dir/evaluation"
  fi
  mkdir -p "$kept"
  (cd "$dir" && tar --exclude=checkpoints --exclude=replay --exclude=videos --exclude=.lock -cf - .) | (cd "$kept" && tar -xf -)
done

for task in $(for spec in $RUNS; do echo "${spec%%:*}"; done | sort -u); do
  first=1
  for metric in $METRICS; do
    out="$REPORTS/$task"
    [ $first = 1 ] || out="$out/${metric//\//_}"
    python recipes/report.py "runs=[$KEPT/$task/*/seed*]" metric="$metric" out_dir="$out"
    first=0
  done
done
