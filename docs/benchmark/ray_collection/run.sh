#!/usr/bin/env bash
# End-to-end frames/s of experiment=cpu/scoop_balls (small quality, 8 envs per simulator, 0.25
# updates per frame) with each way of collecting: on this machine in turns (collector.mode=sync)
# and overlapped (collector.mode=async), and on a local Ray instance with 1 and 2 workers
# (collector=ray). 4 800 frames each (800 random, so frames_per_s covers 4 000 learning frames);
# frames_per_s is the trainer's (frames after learning starts per second of their wall time,
# evaluations and checkpoints excluded). Writes frames_per_s.json and frames_per_s.md here.
#   docs/benchmark/ray_collection/run.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=docs/benchmark/ray_collection
root=${ROOT:-outputs/benchmark_ray_collection}
common=(experiment=cpu/scoop_balls collector.total_frames=4800 collector.init_random_frames=800
        eval.every_frames=100000 eval.episodes=8 checkpoint.every_frames=100000 progress_bar=false plot=false)
run() {
  local name=$1; shift
  rm -rf "$root/$name"
  python recipes/train.py "${common[@]}" "run_dir=$root/$name" "$@"
}
run local_sync collector.mode=sync
run local_async collector.mode=async
run ray_1_worker collector=ray collector.workers=1
run ray_2_workers collector=ray collector.workers=2
python - "$root" "$out" <<'PY'
import json, os, sys
from pathlib import Path
root, out = Path(sys.argv[1]), Path(sys.argv[2])
keys = ("collector_mode", "collector_workers", "frames", "frames_per_s", "updates_per_s", "sim_s", "learn_s", "wall_clock_s")
rows = {}
for name in ("local_sync", "local_async", "ray_1_worker", "ray_2_workers"):
    summary = json.loads((root / name / "summary.json").read_text())
    rows[name] = {k: summary.get(k) for k in keys}
meta = {"cores": os.cpu_count(), "preset": "experiment=cpu/scoop_balls", "total_frames": 4800, "random_frames": 800}
(out / "frames_per_s.json").write_text(json.dumps({"meta": meta, "runs": rows}, indent=2) + "\n")
base = rows["local_sync"]["frames_per_s"]
lines = ["| collection | workers | frames/s | × local sync | sim_s | learn_s |", "|---|---|---|---|---|---|"]
for name, r in rows.items():
    lines.append(f"| {name} | {r['collector_workers']} | {r['frames_per_s']:.1f} | {r['frames_per_s'] / base:.2f} | "
                 f"{r['sim_s']:.1f} | {r['learn_s']:.1f} |")
(out / "frames_per_s.md").write_text("\n".join(lines) + "\n")
print("\n".join(lines))
PY
