"""Roll out a policy on a benchmark env and write the frames as a GIF.

    python recipes/rollout.py env=scoop_balls policy=heuristic out=scoop.gif [env.quality=paper]
    python recipes/rollout.py env=squeeze_double_walls policy=pretrained   # the shipped controller

Prints the episode return and the last step's task metrics. On the music tasks the frames mark
the target keys and the hits, and a piano roll of the script and the hits is written beside the
GIF (``<out>_notes.png``).
"""

from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from fsc_torchrl.training.evaluation import save_gif

POLICIES = ("heuristic", "random", "zero", "pretrained")


def _pretrained(name: str, cfg: DictConfig):
    """The shipped controller of ``name`` and its env (with the transforms it was trained with)."""
    from fsc_torchrl.training.controllers import load_controller
    from fsc_torchrl.training.environment import fluid_env, make_env

    agent = load_controller(name)
    env = make_env(agent.cfg, num_envs=1, seed=int(cfg.seed))
    return env, fluid_env(env), agent.policy


@hydra.main(version_base=None, config_path="../conf", config_name="rollout")
def main(cfg: DictConfig) -> None:
    from fsc_torchrl.envs import make_env
    from fsc_torchrl.envs.heuristics import make_heuristic
    from fsc_torchrl.sim import init_taichi
    from torchrl.envs.utils import ExplorationType, RandomPolicy, set_exploration_type

    if cfg.policy not in POLICIES:
        raise SystemExit(f"unknown policy {cfg.policy!r}; valid: {list(POLICIES)}")
    init_taichi(cfg.arch, cfg.threads)
    name = HydraConfig.get().runtime.choices["env"]
    torch.manual_seed(cfg.seed)
    if cfg.policy == "pretrained":
        env, base, policy = _pretrained(name, cfg)
    else:
        options = {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if k != "task"}
        env = base = make_env(name, num_envs=1, seed=cfg.seed, **options)
        policy = {"heuristic": lambda: make_heuristic(env), "random": lambda: RandomPolicy(env.action_spec),
                  "zero": lambda: (lambda td: td.set("action", torch.zeros(env.action_spec.shape)))}[cfg.policy]()
    steps = int(cfg.steps or base.task.max_steps)
    td = env.reset()
    frames, ret = [base.render(cfg.width)[0].numpy()], 0.0
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for t in range(steps):
            out = env.step(policy(td))
            nxt = out["next"]
            ret += float(nxt["reward"])
            if (t + 1) % cfg.every == 0:
                frames.append(base.render(cfg.width)[0].numpy())
            if bool(nxt["done"]):
                break
            td = nxt.exclude("reward", "done", "terminated", "truncated")
    path = Path(cfg.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_gif(frames, path, cfg.fps)
    metrics = {k: float(v) for k, v in nxt["metrics"].items()}
    print(f"{name} / {cfg.policy}: {t + 1} steps, return {ret:.2f}, final metrics {metrics}")
    print(f"wrote {path} ({len(frames)} frames)")
    task = base.task
    if hasattr(task, "hit_log"):  # the music tasks: the script against what was played
        from fsc_torchrl.envs.music_scripts import KEY_NAMES
        from fsc_torchrl.training.plots import plot_music_notes

        roll = plot_music_notes(task.scripts()[0], task.hit_log(0), task.control_dt,
                                path.with_name(path.stem + "_notes.png"), t + 1, KEY_NAMES,
                                title=f"{name} / {cfg.policy}: {int(metrics['notes_played'])} notes played")
        print(f"wrote {roll}")


if __name__ == "__main__":
    main()
