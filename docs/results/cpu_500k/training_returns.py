"""Training-episode returns of the kept scoop_balls runs, per tenth of the run.

The deterministic evaluations every 50k frames have only 16 episodes each (s.e. ~25 on
scoop_balls, whose episodes score 0, 1 or 2 balls); the training episodes (exploration noise
on) show the trend of a run more clearly. Reads the kept CSV logs, whose ``train/episode_return``
rows are each the mean return of the episodes that ended in one logged batch; the s.e. is over
those rows:

    python docs/results/cpu_500k/training_returns.py [--task scoop_balls]
"""

import argparse
import pathlib

import numpy as np

from fsc_torchrl.training.loggers import read_scalar
from fsc_torchrl.training.plots import TRAIN_RETURN

RUNS = pathlib.Path(__file__).parent / "runs"


def per_tenth(run: pathlib.Path, total: int):
    frames, returns = read_scalar(run, TRAIN_RETURN)
    bins = [returns[(frames >= k * total / 10) & (frames < (k + 1) * total / 10)] for k in range(10)]
    return [(b.mean(), b.std() / np.sqrt(len(b)), len(b)) for b in bins]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="scoop_balls")
    parser.add_argument("--frames", type=int, default=500_000)
    args = parser.parse_args()
    print(f"{args.task}: mean training-episode return per tenth of {args.frames} frames (last tenth ± s.e.)")
    for run in sorted((RUNS / args.task).glob("*/seed*")):
        tenths = per_tenth(run, args.frames)
        last_mean, last_se, last_n = tenths[-1]
        print(f"{run.parent.name:>13} {run.name}: " + " ".join(f"{m:5.0f}" for m, _, _ in tenths)
              + f"   last {last_mean:.1f} ± {last_se:.1f} ({last_n} log rows)")


if __name__ == "__main__":
    main()
