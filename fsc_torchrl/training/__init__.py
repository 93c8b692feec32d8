"""Training, checkpointing and evaluation of controllers, from Hydra configs (``recipes/train.py``,
``recipes/evaluate.py``, ``recipes/report.py``).

>>> from fsc_torchrl.training import compose_config, train
>>> cfg = compose_config(["env=pendulum", "algo=td3", "experiment=cpu/pendulum"])
>>> summary = train(cfg)            # <run_dir>/summary.json, checkpoints/, logs/, learning_curve.png

One module per concept: :mod:`.config` (names, checks, composing, resume), :mod:`.environment`
(env + transforms, specs), :mod:`.networks`, :mod:`.algorithms` (loss and update rule per algo),
:mod:`.exploration`, :mod:`.replay`, :mod:`.trainer` (the loop), :mod:`.checkpoint`,
:mod:`.seeding`, :mod:`.interrupt`, :mod:`.evaluation` (episodes, estimation bias),
:mod:`.tables` (the paper's columns), :mod:`.loggers`, :mod:`.plots`, :mod:`.agent` (a trained
policy back from a checkpoint), :mod:`.policy_eval` (recipes/evaluate.py), :mod:`.comparison`
(recipes/report.py), :mod:`.allocator` (glibc settings for the updates' temporaries),
:mod:`.reference_updates` (each update in plain PyTorch) and :mod:`.update_benchmark`
(``recipes/benchmark.py update=...``).
"""

from .agent import LoadedAgent, load_agent
from .algorithms import ALGOS, Algorithm, make_algorithm
from .checkpoint import CheckpointError, load_checkpoint, load_latest, save_checkpoint, verify_checkpoint
from .config import compose_config, finalize_config, resume_config, validate_config
from .environment import EnvSpecs, make_env, specs_from_config
from .evaluation import EvalResult, run_episodes
from .tables import markdown_table, paper_metrics
from .trainer import Trainer, train

__all__ = [
    "ALGOS", "Algorithm", "CheckpointError", "EnvSpecs", "EvalResult", "LoadedAgent", "Trainer", "compose_config",
    "finalize_config", "load_agent", "load_checkpoint", "load_latest", "make_algorithm", "make_env", "markdown_table",
    "paper_metrics", "resume_config", "run_episodes", "save_checkpoint", "specs_from_config", "train",
    "validate_config", "verify_checkpoint",
]
