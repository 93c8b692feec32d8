"""Physics validation of the MPM simulator.

    python recipes/validate_physics.py case=dam_break out_dir=DIR

runs one case of :mod:`fsc_torchrl.validation` (looked up in its registry) with the parameters of
``conf/case/<name>.yaml`` (override any of them as ``case.<param>=<value>``), writes
``DIR/<name>.json`` (results, parameters, checks) and ``DIR/<name>.png`` (plot), and prints a
summary of the measured numbers and of the checks. Exits with status 0 even if a check fails
(the checks are reported, the tests assert them); ``strict=true`` makes a failed check exit 1.
"""

import json
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf


@hydra.main(version_base=None, config_path="../conf", config_name="validate_physics")
def main(cfg: DictConfig) -> int:
    from fsc_torchrl.sim import init_taichi
    from fsc_torchrl.validation import CASES, plot_case, summary_lines, to_json

    case = OmegaConf.to_container(cfg.case, resolve=True)
    name = case.pop("name")
    if name not in CASES:
        raise SystemExit(f"unknown case {name!r}; valid: {sorted(CASES)}")
    init_taichi(cfg.arch, cfg.threads, fast_compile=bool(cfg.get("fast_compile", False)))
    result = CASES[name].run(**case)
    out_dir = Path(cfg.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path, png_path = out_dir / f"{name}.json", out_dir / f"{name}.png"
    with open(json_path, "w") as f:
        json.dump(to_json(result), f, indent=1)
    plot_case(name, result, png_path)
    for line in summary_lines(name, result):
        print(line)
    print(f"wrote {json_path} and {png_path}")
    if cfg.get("strict", False) and not result["all_checks_passed"]:
        sys.exit(1)
    return 0


if __name__ == "__main__":
    main()
