"""The paired comparisons quoted in README.md, from the per-episode files of the 256-episode evaluations.

    python docs/results/residual_control/paired.py

Every evaluation_256/ and baselines_256/ shares the eval seed (12345) and rounds of 8 envs, so
episode i starts from the same scene in each: a difference per episode removes the scene's own
variance. Prints mean ± s.e. of the per-episode differences.
"""

import json
import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUNS = HERE / "runs" / "scoop_target_balls" / "residual"


def returns(folder: Path) -> list:
    return json.loads((folder / "results.json").read_text())["per_episode"]["return"]


def paired(a: list, b: list) -> str:
    if len(a) != len(b):
        raise ValueError(f"episode counts differ: {len(a)} against {len(b)}")
    d = [x - y for x, y in zip(a, b)]
    mean = sum(d) / len(d)
    se = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1) / len(d))
    return f"{mean:+.1f} ± {se:.1f} ({mean / se:+.1f} s.e., {len(d)} episodes)"


baselines = {name: returns(HERE / "baselines_256" / name) for name in ("random", "heuristic")}
seeds = {int(p.name[4:]): returns(p / "evaluation_256") for p in sorted(RUNS.glob("seed*"))}
for seed, run in seeds.items():
    for name, base in baselines.items():
        print(f"seed {seed} - {name}: {paired(run, base)}")
for a in seeds:
    for b in seeds:
        if a > b:
            print(f"seed {a} - seed {b}: {paired(seeds[a], seeds[b])}")
# the seeds pooled against the heuristic: its episodes appear once per seed, so this s.e. is optimistic
pooled = [x for run in seeds.values() for x in run]
print(f"seeds pooled - heuristic: {paired(pooled, baselines['heuristic'] * len(seeds))}")
