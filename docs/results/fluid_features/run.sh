#!/usr/bin/env bash
# The result set conf/results/fluid_features.yaml (recipes/reproduce.py does the work): train each run
# that is not kept under docs/results/fluid_features/runs/ yet (resume= where an interrupted one left
# checkpoints), evaluate it, keep its small files and controller, and write the report.
#   docs/results/fluid_features/run.sh                                  # every run of the set
#   RUNS="task:label:seed task:label:seed" docs/results/fluid_features/run.sh   # only these
#   docs/results/fluid_features/run.sh dry_run=true                     # the plan; other recipe options too
set -euo pipefail
cd "$(dirname "$0")/../../.."
only=()
if [ -n "${RUNS:-}" ]; then only=("only=[$(echo $RUNS | tr ' ' ',')]"); fi
exec python recipes/reproduce.py results=fluid_features "${only[@]}" "$@"
