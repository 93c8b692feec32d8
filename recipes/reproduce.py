"""One command per table and figure: train, evaluate, keep and report a result set.

    python recipes/reproduce.py results=table1 budget=cpu                # Table 1 and Fig. 3 on this machine
    python recipes/reproduce.py results=table1 budget=paper              # the paper's settings (a GPU machine)
    python recipes/reproduce.py results=table2 budget=cpu dry_run=true   # the plan: each run's state and command
    python recipes/reproduce.py results=cpu_500k 'only=[scoop_balls:td3:1]'
    python recipes/reproduce.py results=fig13 report_only=true           # the report from the kept runs

A result set (conf/results/<name>.yaml) lists its runs, evaluations and budgets (relative paths
are the checkout's, wherever the command runs from); a run already
kept in the checkout is not trained again, an interrupted one resumes (see
fsc_torchrl/training/result_sets.py and the README's "Reproducing the paper").
"""

import logging
import os

import hydra
from omegaconf import DictConfig

from fsc_torchrl.training.config import conf_dir
from fsc_torchrl.training.result_sets import (check_presets, execute, plan_markdown, result_set_from_config,
                                              write_set_report)

log = logging.getLogger("reproduce")


@hydra.main(version_base=None, config_path="../conf", config_name="reproduce")
def main(cfg: DictConfig) -> None:
    os.chdir(conf_dir().parent)  # a set's relative paths (outputs/..., docs/results/...) are the checkout's
    result_set = result_set_from_config(cfg.results)
    runs = result_set.plan(str(cfg.budget), only=list(cfg.only) if cfg.only else None)
    print(plan_markdown(result_set, runs, str(cfg.budget)))
    if cfg.check and not cfg.report_only:
        check_presets(result_set, runs, str(cfg.budget))
    if cfg.dry_run:
        return
    if not cfg.report_only:
        execute(result_set, runs, str(cfg.budget))
    # the report covers every kept run of the set, not only those of `only`
    for name, path in write_set_report(result_set, result_set.plan(str(cfg.budget)), str(cfg.budget)).items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
