"""Collect fluid velocity fields of one env for autoencoder training (config: conf/collect_fields.yaml).

    python recipes/collect_fields.py env=scoop_balls env.quality=small episodes=24 [num_envs=4]

Writes float16 shards ``[N, C, *grid]`` (m/s) under ``out_dir`` (default
``outputs/fields/<env>_<quality>``), split by episode into train/val; rerunning the same
command continues after the last complete round (a larger ``episodes`` extends the store).
"""

import json

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf


def run(cfg: DictConfig) -> dict:
    from fsc_torchrl.envs import make_env
    from fsc_torchrl.features.collection import CollectionSettings, collect_fields
    from fsc_torchrl.features.dataset import FieldStore
    from fsc_torchrl.features.geometry import env_field_geometry
    from fsc_torchrl.sim import init_taichi

    name = HydraConfig.get().runtime.choices["env"]
    options = {k: v for k, v in OmegaConf.to_container(cfg.env, resolve=True).items() if k != "task"}
    settings = CollectionSettings(
        episodes=cfg.episodes, steps_per_episode=cfg.steps_per_episode, frame_every=cfg.frame_every,
        policy_weights=dict(cfg.policy_weights), heuristic_noise=cfg.heuristic_noise,
        random_hold_steps=cfg.random_hold_steps, val_fraction=cfg.val_fraction, seed=cfg.seed)
    # open the store first (no Taichi needed): a resume with other settings fails before any compile
    field_shape, mask = env_field_geometry(name, options.get("quality"))
    # everything that shapes the data distribution must match when resuming; episodes may grow
    identity = {"env_options": options, "num_envs": cfg.num_envs,
                **{k: v for k, v in settings.to_dict().items() if k != "episodes"}}
    store = FieldStore.create_or_resume(cfg.out_dir, name, identity, field_shape, mask)
    init_taichi(cfg.arch, cfg.threads, fast_compile=cfg.fast_compile)
    env = make_env(name, num_envs=cfg.num_envs, seed=cfg.seed, **options)
    if tuple(env.observation_spec["fluid_velocity"].shape[1:]) != tuple(field_shape):
        raise RuntimeError(f"env {name} gives fields {tuple(env.observation_spec['fluid_velocity'].shape[1:])}, "
                           f"its geometry says {field_shape}")
    summary = collect_fields(env, store, settings, progress=cfg.progress)
    print(f"{name} ({options.get('quality')}): {json.dumps(summary)} -> {store.root}")
    return summary


@hydra.main(version_base=None, config_path="../conf", config_name="collect_fields")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
