"""Ship a trained controller in the package (fsc_torchrl/training/pretrained/<name>.pt).

    python recipes/export_controller.py checkpoint=<run_dir> name=squeeze_double_walls

It then evaluates with ``recipes/evaluate.py policy=pretrained env_name=<name>`` and rolls out with
``recipes/rollout.py env=<name> policy=pretrained``. See conf/export_controller.yaml.
"""

import hydra
from omegaconf import DictConfig

from fsc_torchrl.training.controllers import export_controller


@hydra.main(version_base=None, config_path="../conf", config_name="export_controller")
def main(cfg: DictConfig) -> None:
    if cfg.checkpoint is None or cfg.name is None:
        raise SystemExit("needs checkpoint=<run dir | checkpoint folder | state.pt> and name=<task>")
    path = export_controller(cfg.checkpoint, str(cfg.name), directory=cfg.out_dir, info=dict(cfg.info or {}))
    print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
