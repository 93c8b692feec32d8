"""Figure of the actor-saturation runs: python docs/results/actor_saturation/plot.py (writes saturation.png)."""

import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).parent
RUNS = [("td3", "none"), ("td3", "quadratic"), ("td3", "hinge"),
        ("two_step_sd3", "none"), ("two_step_sd3", "quadratic"), ("two_step_sd3", "hinge")]
STYLE = {"none": "C3", "quadratic": "C1", "hinge": "C0"}


def main() -> None:
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for row, algo in enumerate(("td3", "two_step_sd3")):
        for algo_, penalty in RUNS:
            if algo_ != algo:
                continue
            probes = [json.loads(line) for line in open(HERE / f"{algo}_{penalty}.jsonl")]
            frames = [p["frames"] for p in probes]
            axes[row, 0].plot(frames, [p["a0_pretanh_p95"] for p in probes], color=STYLE[penalty], label=penalty)
            with open(HERE / f"{algo}_{penalty}_eval.csv") as fh:
                evals = [(int(float(a)), float(b)) for a, b in csv.reader(fh)]
            axes[row, 1].plot(*zip(*evals), "o-", color=STYLE[penalty], label=penalty)
        axes[row, 0].set_ylabel(f"{algo}: 95th percentile of |u|")
        axes[row, 0].axhline(2.6467, color="0.5", ls=":", lw=1)
        axes[row, 0].set_yscale("log")
        axes[row, 1].set_ylabel(f"{algo}: evaluation return")
        for ax in axes[row]:
            ax.grid(alpha=0.3)
            ax.legend(title="pre-tanh penalty")
    for ax in axes[1]:
        ax.set_xlabel("env frames")
    fig.suptitle("squeeze_double_walls, cpu preset (40k frames), seed 0")
    fig.tight_layout()
    fig.savefig(HERE / "saturation.png", dpi=110)


if __name__ == "__main__":
    main()
