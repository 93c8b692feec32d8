"""Compare training runs: convergence curves (mean ± std over seeds) and a results table.

    python recipes/report.py 'runs=[outputs/train/scoop_balls/*/*]'
    python recipes/report.py 'runs=[dir1,dir2]' out_dir=outputs/report/scoop

Writes ``out_dir``/convergence_<env>.png, comparison.md and comparison.json (see conf/report.yaml).
"""

import hydra
from omegaconf import DictConfig, OmegaConf

from fsc_torchrl.training.comparison import expand_runs, load_runs, write_report


@hydra.main(version_base=None, config_path="../conf", config_name="report")
def main(cfg: DictConfig) -> None:
    cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    run_dirs = expand_runs(cfg.runs)
    if not run_dirs:
        raise SystemExit(f"no train run directory matches runs={list(cfg.runs)}")
    report = write_report(load_runs(run_dirs, cfg.group_by, evaluation=cfg.evaluation), cfg.out_dir, metric=cfg.metric)
    print(open(f"{cfg.out_dir}/comparison.md").read())
    print("plots:", ", ".join(report["plots"].values()))


if __name__ == "__main__":
    main()
