"""Train a controller (the paper's method by default) on one benchmark task.

    python recipes/train.py                                    # two_step_sd3 on scoop_balls, small quality, a few minutes
    python recipes/train.py experiment=cpu/scoop_balls seed=1  # the 15-minute CPU preset
    python recipes/train.py experiment=paper/scoop_balls       # paper hyperparameters (5M frames)
    python recipes/train.py env=pendulum algo=td3 experiment=cpu/pendulum
    python recipes/train.py resume=<run_dir> [collector.total_frames=...]

Everything of a run goes to ``run_dir`` (default outputs/train/<env>/<algo>/<timestamp>):
config.yaml, logs/scalars/*.csv, checkpoints/, summary.json and learning_curve.png. Ctrl-C
(SIGINT) or SIGTERM writes a checkpoint and stops; ``resume=<run_dir>`` continues it.
The loop and its pieces live in :mod:`fsc_torchrl.training`.
"""

import json

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from fsc_torchrl.training import finalize_config, resume_config, train

SUMMARY_KEYS = ("frames", "updates", "interrupted", "final_eval_return", "final_eval_return_std", "metrics", "wall_clock_s",
                "env_steps_per_s", "run_dir")


@hydra.main(version_base=None, config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> None:
    cfg = finalize_config(cfg)
    if cfg.resume is not None:
        cfg = resume_config(cfg, HydraConfig.get().overrides.task)
    summary = train(cfg)
    print(json.dumps({k: summary.get(k) for k in SUMMARY_KEYS}, indent=2))


if __name__ == "__main__":
    main()
