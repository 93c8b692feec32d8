"""Evaluate a trained checkpoint (or a baseline) with the paper's metrics.

    python recipes/evaluate.py checkpoint=<run_dir> episodes=20
    python recipes/evaluate.py checkpoint=<run_dir> env.quality=paper     # the other quality (64² <-> 128²)
    python recipes/evaluate.py policy=heuristic env_name=scoop_balls episodes=20
    python recipes/evaluate.py checkpoint=<run_dir> policy=random
    python recipes/evaluate.py checkpoint=<run_dir> 'resolutions=[1,1.5,2,3,4]'  # Fig. 9: transfer.md

Writes ``out_dir``/results.json (per-column mean ± std, estimation bias, per-episode values),
results.md (the table) and rollout.gif; prints the table. See conf/evaluate.yaml.
"""

import hydra
from omegaconf import DictConfig, OmegaConf

from fsc_torchrl.training.policy_eval import TRANSFER_MD, evaluate, evaluate_transfer, results_markdown


@hydra.main(version_base=None, config_path="../conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))  # fix out_dir's timestamp once
    if cfg.get("resolutions") is not None:
        evaluate_transfer(cfg)
        print(open(f"{cfg.out_dir}/{TRANSFER_MD}").read())
        print(f"wrote {cfg.out_dir}/{TRANSFER_MD}")
        return
    results = evaluate(cfg)
    print(results_markdown(results))
    print(f"wrote {cfg.out_dir}/results.json" + (f" and {results['video']}" if "video" in results else ""))


if __name__ == "__main__":
    main()
