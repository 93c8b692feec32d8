"""Reference returns of the untrained baselines (uniform random actions and each task's scripted
heuristic), measured once per env and quality by ``recipes/baselines.py`` and shipped in
``baselines.json`` next to this module, so that a training run can draw them beside its learning
curve and its summary can say how far it got without re-running them.

Every entry is measured with the protocol of ``recipes/evaluate.py`` (deterministic policies, no
exploration noise; env seed ``seed`` and ``torch.manual_seed(seed)`` for the random policy;
episodes in rounds of ``num_envs``): ``mean``, ``std`` (over episodes), ``se`` (standard error,
``std / sqrt(episodes)``) and ``episodes``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Dict, Iterable, Optional

BASELINES_FILE = Path(__file__).with_name("baselines.json")
POLICIES = ("random", "heuristic")


def load_baselines(env_name: str, quality: Optional[str], path: Path = BASELINES_FILE) -> Dict[str, dict]:
    """``{policy: {mean, std, se, episodes, ...}}`` measured on ``env_name`` at ``quality``
    (empty when none was measured, e.g. for gym tasks)."""
    if not Path(path).is_file():
        return {}
    table = json.loads(Path(path).read_text())
    return dict(table.get(env_name, {}).get(str(quality), {}))


def measure_baseline(env_name: str, quality: str, policy: str, *, episodes: int, seed: int, num_envs: int,
                     threads: Optional[int] = None) -> dict:
    """Run ``policy`` (``random`` | ``heuristic``) on ``env_name`` with evaluate's protocol."""
    from omegaconf import OmegaConf

    from .config import conf_dir
    from .policy_eval import evaluate

    if policy not in POLICIES:
        raise ValueError(f"unknown baseline policy {policy!r}; valid: {list(POLICIES)}")
    cfg = OmegaConf.load(conf_dir() / "evaluate.yaml")
    for key in ("defaults", "hydra"):
        cfg.pop(key, None)
    cfg.merge_with({"policy": policy, "env_name": env_name, "episodes": int(episodes), "num_envs": int(num_envs),
                    "seed": int(seed), "video": False, "threads": threads, "env": {"quality": quality},
                    "out_dir": None})
    results = evaluate(cfg, write=False)
    ret = results["return"]
    return {"mean": ret["mean"], "std": ret["std"], "se": ret["std"] / math.sqrt(results["episodes"]),
            "episodes": results["episodes"], "seed": int(seed),
            "metrics": {k: v["mean"] for k, v in results["metrics"].items()}}


def update_baselines(entries: Iterable[tuple], path: Path = BASELINES_FILE) -> dict:
    """Merge ``(env_name, quality, policy, entry)`` tuples into the JSON file at ``path``."""
    path = Path(path)
    table = json.loads(path.read_text()) if path.is_file() else {}
    for env_name, quality, policy, entry in entries:
        table.setdefault(env_name, {}).setdefault(str(quality), {})[policy] = entry
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(table, indent=2, sort_keys=True) + "\n")
    tmp.replace(path)
    return table
