"""Measure the untrained baselines of the benchmark tasks and store them for the learning curves.

    python recipes/baselines.py                                        # every task, small quality
    python recipes/baselines.py 'envs=[scoop_balls]' 'qualities=[paper]' episodes=64

Each (env, quality, policy) runs ``episodes`` deterministic episodes with recipes/evaluate.py's
protocol and is merged into ``out`` (default: fsc_torchrl/training/baselines.json), which
``recipes/train.py`` reads for its summary and learning_curve.png. See conf/baselines.yaml.
"""

import hydra
from omegaconf import DictConfig

from fsc_torchrl.training.baselines import BASELINES_FILE, POLICIES, measure_baseline, update_baselines


@hydra.main(version_base=None, config_path="../conf", config_name="baselines")
def main(cfg: DictConfig) -> None:
    from fsc_torchrl.envs import ENVS

    for name in cfg.envs:
        if name not in ENVS:
            raise ValueError(f"unknown env {name!r}; valid: {list(ENVS)}")
    for policy in cfg.policies:
        if policy not in POLICIES:
            raise ValueError(f"unknown baseline policy {policy!r}; valid: {list(POLICIES)}")
    if int(cfg.episodes) != cfg.episodes or cfg.episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {cfg.episodes!r}")
    out = cfg.out or BASELINES_FILE
    for name in cfg.envs:
        for quality in cfg.qualities:
            for policy in cfg.policies:
                entry = measure_baseline(name, quality, policy, episodes=int(cfg.episodes), seed=int(cfg.seed),
                                         num_envs=int(cfg.num_envs), threads=cfg.threads)
                update_baselines([(name, quality, policy, entry)], out)  # written as it comes
                print(f"{name} {quality} {policy}: {entry['mean']:.1f} ± {entry['se']:.1f} (se, "
                      f"{entry['episodes']} episodes)", flush=True)


if __name__ == "__main__":
    main()
