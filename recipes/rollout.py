"""Roll out a policy on a benchmark env and write the frames as a GIF.

    python recipes/rollout.py env=scoop_balls policy=heuristic out=scoop.gif [env.quality=paper]

Prints the episode return and the last step's task metrics.
"""

from pathlib import Path

import hydra
import imageio.v2 as imageio
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

POLICIES = ("heuristic", "random", "zero")


@hydra.main(version_base=None, config_path="../conf", config_name="rollout")
def main(cfg: DictConfig) -> None:
    from fsc_torchrl.envs import make_env
    from fsc_torchrl.envs.heuristics import make_heuristic
    from fsc_torchrl.sim import init_taichi
    from torchrl.envs.utils import RandomPolicy

    if cfg.policy not in POLICIES:
        raise SystemExit(f"unknown policy {cfg.policy!r}; valid: {list(POLICIES)}")
    init_taichi(cfg.arch, cfg.threads)
    name = HydraConfig.get().runtime.choices["env"]
    options = {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if k != "task"}
    env = make_env(name, num_envs=1, seed=cfg.seed, **options)
    torch.manual_seed(cfg.seed)
    policy = {"heuristic": lambda: make_heuristic(env), "random": lambda: RandomPolicy(env.action_spec),
              "zero": lambda: (lambda td: td.set("action", torch.zeros(env.action_spec.shape)))}[cfg.policy]()
    steps = int(cfg.steps or env.task.max_steps)
    td = env.reset()
    frames, ret = [env.render(cfg.width)[0].numpy()], 0.0
    for t in range(steps):
        out = env.step(policy(td))
        nxt = out["next"]
        ret += float(nxt["reward"])
        if (t + 1) % cfg.every == 0:
            frames.append(env.render(cfg.width)[0].numpy())
        if bool(nxt["done"]):
            break
        td = nxt.exclude("reward", "done", "terminated", "truncated")
    path = Path(cfg.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(path, [np.asarray(f) for f in frames], duration=1.0 / cfg.fps, loop=0)
    metrics = {k: float(v) for k, v in nxt["metrics"].items()}
    print(f"{name} / {cfg.policy}: {t + 1} steps, return {ret:.2f}, final metrics {metrics}")
    print(f"wrote {path} ({len(frames)} frames)")


if __name__ == "__main__":
    main()
