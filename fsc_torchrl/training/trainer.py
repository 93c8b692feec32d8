"""The training loop of ``recipes/train.py``, top to bottom in :meth:`Trainer.run`.

Per collector batch (``[num_envs, frames_per_batch / num_envs]`` from TorchRL's ``Collector``
over the batched env; uniform random actions for the first ``init_random_frames``):

1. log the episodes that ended (return, length, last-step task metrics);
2. off-policy: turn the batch into multi-step rows (:class:`~fsc_torchrl.data.NStepTransitionBuilder`)
   and store them (FEDG: routed to D and D_Omega by :class:`~fsc_torchrl.data.FEDGRouter`);
3. off-policy: ``floor((frames - learning_starts) * utd_ratio)`` updates in all so far, each on a
   uniform batch (FEDG: D and D_Omega mixed by :class:`~fsc_torchrl.data.MixedReplaySampler`);
   on-policy (PPO): epochs over the batch, which is then dropped;
4. every ``eval.every_frames`` a deterministic evaluation on a separate env, every
   ``checkpoint.every_frames`` a checkpoint; SIGINT/SIGTERM checkpoint and stop.

At the end: a final evaluation, a checkpoint, ``summary.json`` and ``learning_curve.png``.
Counters depend on frames only, so an interrupted and resumed run reaches the same frame,
update and replay counts as an uninterrupted one.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Dict, Optional

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType
from torchrl.record.loggers import generate_exp_name

from . import checkpoint as ckpt
from .algorithms import Algorithm, make_algorithm
from .config import CONFIG_FILE, DETERMINISTIC, LEARNING_CURVE_FILE, SUMMARY_FILE, validate_config
from .environment import EnvSpecs, episode_length, is_gym_env, make_env
from .evaluation import EvalResult, run_episodes
from .exploration import make_exploration
from .interrupt import StopRequest
from .loggers import RunLogger
from .plots import plot_learning_curve
from .replay import make_replay_buffer, storable_rows
from .seeding import (env_rng_state, global_rng_state, module_generators, seed_everything, set_env_rng_state,
                      set_global_rng_state)
from .tables import jsonable, paper_metrics

log = logging.getLogger(__name__)

#: evaluation episodes use other initial states than training ones
EVAL_SEED_OFFSET = 10_000
TASK_BUFFER, GUIDE_BUFFER = "task", "guide"
STATE_FORMAT = 1


@dataclass
class Counters:
    """Progress of a run (checkpointed)."""

    frames: int = 0
    updates: int = 0
    episodes: int = 0
    batches: int = 0
    wall_clock_s: float = 0.0
    last_eval_frames: int = 0
    last_checkpoint_frames: int = 0


class Trainer:
    """Everything of one run, built from a finalized train config (see :mod:`.config`).

    ``on_batch(trainer)`` (optional) is called after each batch's updates (tests use it to send
    a signal at a known point).
    """

    def __init__(self, cfg: DictConfig, on_batch: Optional[Callable[["Trainer"], None]] = None) -> None:
        validate_config(cfg)
        self.cfg = cfg
        self.on_batch = on_batch
        self.run_dir = Path(cfg.run_dir)
        resuming = cfg.get("resume") is not None
        if not resuming and ckpt.list_checkpoints(self.run_dir):
            raise FileExistsError(f"run_dir={str(self.run_dir)!r} already holds a run with checkpoints; continue it "
                                  f"with resume={self.run_dir} or choose another run_dir")
        torch.set_num_threads(int(cfg.torch_threads))
        if not is_gym_env(cfg.env):
            from ..sim import init_taichi

            init_taichi(cfg.arch, cfg.threads, fast_compile=bool(cfg.fast_compile))
        self.run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, self.run_dir / CONFIG_FILE, resolve=True)
        # first, so that a missing logging backend fails before the envs are built
        self.logger = RunLogger(cfg.logger, self.run_dir, generate_exp_name(cfg.algo.name, cfg.env_name))
        seed_everything(int(cfg.seed))

        col = cfg.collector
        self.episode_length = episode_length(cfg.env)
        self.env = make_env(cfg, num_envs=col.num_envs, seed=int(cfg.seed), device=cfg.device)
        self.eval_env = make_env(cfg, num_envs=min(cfg.eval.num_envs, cfg.eval.episodes),
                                 seed=int(cfg.seed) + EVAL_SEED_OFFSET, device=cfg.device)
        self.specs = EnvSpecs.from_env(self.env, self.episode_length)
        self.algorithm: Algorithm = make_algorithm(cfg, self.specs)
        self._build_policy()
        self._build_replay()
        self.counters = Counters()
        self._session_start, self._session_wall = time.perf_counter(), 0.0
        self.last_eval: Optional[EvalResult] = None
        self.latest: Dict[str, float] = {}
        self.checkpoint_path: Optional[Path] = None
        self._warned_no_subgoal = False
        if resuming:
            self._restore()
        else:
            self.logger.log_hparams(cfg)

    # -- construction ---------------------------------------------------------------------------
    def _build_policy(self) -> None:
        cfg = self.cfg
        acting = self.algorithm.policy
        self.selector = None
        if cfg.fedg.enabled:
            if not self.specs.has_subgoal_reward:
                raise ValueError(f"fedg=on needs the env's subgoal_reward; env {cfg.env_name!r} has none")
            from ..modules import FEDGGuideSelector

            self.selector = FEDGGuideSelector(acting, cfg.fedg.guide_prob, subgoal_atol=cfg.fedg.subgoal_atol,
                                              seed=int(cfg.seed))
            acting = self.selector
        self.noise = None
        if self.algorithm.family == DETERMINISTIC:
            self.noise = make_exploration(cfg.exploration, self.specs.action_spec, self.episode_length, seed=int(cfg.seed))
            self.policy = TensorDictSequential(acting, self.noise)
        else:  # SAC and PPO explore by sampling their stochastic policy
            self.policy = acting

    def _build_replay(self) -> None:
        cfg = self.cfg
        self.buffers: Dict[str, object] = {}
        self.builder = self.router = self.sampler = None
        if self.algorithm.on_policy:
            return
        from ..data import FEDGRouter, MixedReplaySampler, NStepTransitionBuilder

        scratch = Path(cfg.replay.scratch_dir) if cfg.replay.scratch_dir else self.run_dir / "replay"
        if cfg.replay.storage == "disk" and cfg.get("resume") is not None:
            # the memmap files of the previous session: the checkpoint's copy replaces them
            for name in (TASK_BUFFER, GUIDE_BUFFER):
                shutil.rmtree(scratch / name, ignore_errors=True)
        self.buffers[TASK_BUFFER] = make_replay_buffer(cfg.replay, device=cfg.device, scratch_dir=scratch / TASK_BUFFER)
        self.builder = NStepTransitionBuilder(self.algorithm.num_steps)
        if cfg.fedg.enabled:
            self.buffers[GUIDE_BUFFER] = make_replay_buffer(cfg.replay, device=cfg.device, scratch_dir=scratch / GUIDE_BUFFER)
            self.router = FEDGRouter(subgoal_atol=cfg.fedg.subgoal_atol, subgoal_terminates=cfg.fedg.subgoal_terminates)
            self.sampler = MixedReplaySampler(self.buffers[TASK_BUFFER], self.buffers[GUIDE_BUFFER],
                                              ratio=tuple(cfg.fedg.ratio))
        else:
            self.sampler = self.buffers[TASK_BUFFER]

    # -- checkpoints ------------------------------------------------------------------------------
    def _generators(self) -> Dict[str, torch.Generator]:
        return module_generators(self.noise, self.selector)

    def state_dict(self) -> dict:
        return {
            "format": STATE_FORMAT,
            "counters": asdict(self.counters),
            "algorithm": self.algorithm.state_dict(),
            "builder": None if self.builder is None else self.builder.state_dict(),
            "noise": None if self.noise is None else self.noise.state_dict(),
            "generators": {k: g.get_state() for k, g in self._generators().items()},
            "rng": global_rng_state(),
            "env_rng": env_rng_state(self.env),
            "config": OmegaConf.to_container(self.cfg, resolve=True),
        }

    def save_checkpoint(self) -> Path:
        self.counters.wall_clock_s = self._wall_clock()
        self._session_start, self._session_wall = time.perf_counter(), self.counters.wall_clock_s
        self.counters.last_checkpoint_frames = self.counters.frames
        path = ckpt.save_checkpoint(self.run_dir, self.counters.frames, self.state_dict(), self.buffers,
                                    keep=int(self.cfg.checkpoint.keep), checksum=bool(self.cfg.checkpoint.checksum))
        self.checkpoint_path = path
        return path

    def _restore(self) -> None:
        path, state = ckpt.load_latest(self.run_dir, self.buffers, map_location=self.cfg.device)
        if state.get("format") != STATE_FORMAT:
            raise ckpt.CheckpointError(f"{path}: unknown checkpoint format {state.get('format')!r}")
        self.algorithm.load_state_dict(state["algorithm"])
        if self.noise is not None and state["noise"] is not None:
            self.noise.load_state_dict(state["noise"])
        for name, gen in self._generators().items():
            if name in state["generators"]:
                gen.set_state(state["generators"][name])
        self.counters = Counters(**state["counters"])
        self._session_wall = self.counters.wall_clock_s
        if self.builder is not None and state["builder"] is not None:
            self.builder.load_state_dict(state["builder"])
            # the envs restart with fresh episodes: the pending rows end here, as at a time limit
            rows = self.builder.flush()
            if rows is not None:
                self._store(rows)
        set_global_rng_state(state["rng"])
        set_env_rng_state(self.env, state["env_rng"])
        self.checkpoint_path = path
        log.info("resumed %s at %d frames, %d updates", path, self.counters.frames, self.counters.updates)

    # -- data -----------------------------------------------------------------------------------
    def _store(self, rows: TensorDictBase) -> None:
        if not rows.numel():
            return
        if self.router is not None:
            _, num_guide = self.router.extend(rows, self.buffers[TASK_BUFFER], self.buffers[GUIDE_BUFFER])
            if num_guide == rows.numel() and not self._warned_no_subgoal:
                self._warned_no_subgoal = True
                log.warning("r_Omega(s) was 0 at every stored state so far: env %r may define no sub-goal "
                            "(the 2D tasks define none), so D_Omega trains the guide on a zero reward",
                            self.cfg.env_name)
        else:
            self.buffers[TASK_BUFFER].extend(rows)

    def replay_size(self) -> int:
        return sum(len(b) for b in self.buffers.values())

    def _episode_stats(self, batch: TensorDictBase) -> Dict[str, float]:
        done = batch.get(("next", "done")).reshape(batch.shape)
        count = int(done.sum())
        self.counters.episodes += count
        if not count:
            return {}
        nxt = batch.get("next")
        out = {"train/episode_return": nxt.get("episode_reward").reshape(batch.shape)[done].float().mean().item(),
               "train/episode_length": nxt.get("step_count").reshape(batch.shape)[done].float().mean().item()}
        if "metrics" in nxt.keys():
            for key, value in nxt.get("metrics").items():
                out[f"train/metrics/{key}"] = value.reshape(batch.shape)[done].float().mean().item()
        return out

    # -- learning -------------------------------------------------------------------------------
    def _updates_due(self) -> int:
        """Updates owed after ``frames`` frames: a function of frames only (resumes catch up)."""
        starts = int(self.cfg.optim.learning_starts)
        if self.counters.frames < starts:
            return 0
        return int(math.floor((self.counters.frames - starts) * float(self.cfg.optim.utd_ratio))) - self.counters.updates

    def _learn(self, batch: TensorDictBase, stop: StopRequest) -> Dict[str, float]:
        # TorchRL's batched envs change torch's thread count when their workers stop or start
        # (SerialEnv.close adds its workers' threads back): re-apply ours before the heavy part
        torch.set_num_threads(int(self.cfg.torch_threads))
        if self.algorithm.on_policy:
            out = self.algorithm.update_on_policy(batch)
            self.counters.updates = self.algorithm.num_updates
            return out
        sums: Dict[str, float] = {}
        counts: Dict[str, int] = {}
        batch_size = int(self.cfg.optim.batch_size)
        for _ in range(self._updates_due()):
            if stop.requested:
                break
            out = self.algorithm.update(self.sampler.sample(batch_size))
            self.counters.updates += 1
            for k, v in out.items():
                sums[k] = sums.get(k, 0.0) + v
                counts[k] = counts.get(k, 0) + 1
        return {k: sums[k] / counts[k] for k in sums}

    def evaluate(self) -> EvalResult:
        cfg = self.cfg
        torch.set_num_threads(int(cfg.torch_threads))
        result = run_episodes(self.eval_env, self.policy, int(cfg.eval.episodes), max_steps=self.episode_length,
                              gamma=float(cfg.optim.gamma), q_fn=self.algorithm.q_value)
        self.counters.last_eval_frames = self.counters.frames
        self.last_eval = result
        scalars = result.scalars()
        self.latest["eval"] = scalars["eval/return"]
        self.logger.log(scalars, self.counters.frames)
        return result

    # -- the loop -------------------------------------------------------------------------------
    def _wall_clock(self) -> float:
        return self._session_wall + time.perf_counter() - self._session_start

    def _collector(self) -> Collector:
        col = self.cfg.collector
        remaining = int(col.total_frames) - self.counters.frames
        random_frames = 0 if self.algorithm.on_policy else max(0, int(col.init_random_frames) - self.counters.frames)
        if self.algorithm.on_policy and col.init_random_frames:
            log.info("algo=%s is on-policy: collector.init_random_frames=%d is ignored", self.cfg.algo.name,
                     col.init_random_frames)
        return Collector(self.env, self.policy, frames_per_batch=int(col.frames_per_batch), total_frames=remaining,
                         init_random_frames=random_frames or None, exploration_type=ExplorationType.RANDOM,
                         auto_register_policy_transforms=False)  # InitTracker is already in the env

    def run(self) -> dict:
        """Train to ``collector.total_frames`` (or until a stop signal); return the summary."""
        from tqdm.auto import tqdm

        cfg, c = self.cfg, self.counters
        total = int(cfg.collector.total_frames)
        self._session_start, self._session_wall = time.perf_counter(), c.wall_clock_s
        session_frames, session_start = 0, time.perf_counter()
        with StopRequest() as stop:
            self.stop = stop
            if c.frames < total:
                collector = self._collector()
                bar = tqdm(total=total, initial=c.frames, unit="frame", disable=not cfg.progress_bar, dynamic_ncols=True,
                           desc=f"{cfg.algo.name} {cfg.env_name}")
                batch_start = time.perf_counter()
                try:
                    for batch in collector:
                        c.frames += batch.numel()
                        c.batches += 1
                        session_frames += batch.numel()
                        scalars = self._episode_stats(batch)
                        if self.builder is not None:
                            self._store(self.builder(storable_rows(batch)))
                        scalars.update(self._learn(batch, stop))
                        now = time.perf_counter()
                        scalars.update({"train/fps": batch.numel() / max(now - batch_start, 1e-9),
                                        "train/updates": c.updates, "train/replay_size": self.replay_size(),
                                        "wall_clock_s": self._wall_clock()})
                        batch_start = now
                        self.logger.log(scalars, c.frames)
                        if "train/episode_return" in scalars:
                            self.latest["train"] = scalars["train/episode_return"]
                        if (c.frames // int(cfg.eval.every_frames) > c.last_eval_frames // int(cfg.eval.every_frames)
                                and not stop.requested):  # a stop request wants the checkpoint, not an evaluation
                            self.evaluate()
                        if c.frames // int(cfg.checkpoint.every_frames) > c.last_checkpoint_frames // int(cfg.checkpoint.every_frames):
                            self.save_checkpoint()
                        bar.update(batch.numel())
                        bar.set_postfix(fps=f"{session_frames / max(now - session_start, 1e-9):.0f}",
                                        **{f"{k}_return": f"{v:.1f}" for k, v in self.latest.items()})
                        if self.on_batch is not None:
                            self.on_batch(self)
                        if stop.requested or c.frames >= total:
                            break
                finally:
                    bar.close()
                    collector.shutdown(close_env=False)  # the env's generators go into the last checkpoint
            interrupted = stop.requested
            if not interrupted:
                if self.builder is not None:
                    # the run ends every episode here: store the rows still waiting for a continuation
                    rows = self.builder.flush()
                    if rows is not None:
                        self._store(rows)
                if self.last_eval is None or c.last_eval_frames != c.frames:
                    self.evaluate()
            path = self.save_checkpoint()
        session_s = time.perf_counter() - session_start
        summary = self.summary(interrupted, path, session_frames / max(session_s, 1e-9))
        with open(self.run_dir / SUMMARY_FILE, "w") as fh:
            json.dump(jsonable(summary), fh, indent=2)
        if cfg.plot:
            plot_learning_curve(self.run_dir, self.run_dir / LEARNING_CURVE_FILE, title=f"{cfg.algo.name} on {cfg.env_name}")
        self.logger.close()
        for env in (self.env, self.eval_env):
            if not env.is_closed:
                env.close(raise_if_closed=False)
        if interrupted:
            log.warning("stopped by %s at %d frames; continue with resume=%s", stop.signal_name, c.frames, self.run_dir)
        return summary

    def summary(self, interrupted: bool, checkpoint_path: Path, session_fps: float) -> dict:
        cfg, c, res = self.cfg, self.counters, self.last_eval
        out = {
            "env": cfg.env_name, "algo": cfg.algo.name, "seed": int(cfg.seed), "exploration": cfg.exploration.kind,
            "features": cfg.features.kind, "fedg": bool(cfg.fedg.enabled),
            "frames": c.frames, "total_frames": int(cfg.collector.total_frames), "updates": c.updates,
            "episodes": c.episodes, "replay_size": self.replay_size(),
            "wall_clock_s": round(c.wall_clock_s, 2),
            "env_steps_per_s": round(c.frames / c.wall_clock_s, 2) if c.wall_clock_s > 0 else None,
            "session_env_steps_per_s": round(session_fps, 2),
            "interrupted": interrupted, "checkpoint": str(checkpoint_path), "run_dir": str(self.run_dir),
        }
        if res is not None:
            out.update({
                "eval_frames": c.last_eval_frames, "eval_episodes": res.episodes,
                "final_eval_return": float(res.returns.mean()), "final_eval_return_std": float(res.returns.std()),
                "metrics": {k: float(v.mean()) for k, v in res.metrics.items()},
                "paper_metrics": paper_metrics(cfg.env_name, res),
                "q_bias": None if res.q_bias is None else float(res.q_bias.mean()),
            })
        return out


def train(cfg: DictConfig, on_batch: Optional[Callable[[Trainer], None]] = None) -> dict:
    """Run one training run of finalized config ``cfg``; returns the summary (also in
    ``<run_dir>/summary.json``)."""
    return Trainer(cfg, on_batch=on_batch).run()
