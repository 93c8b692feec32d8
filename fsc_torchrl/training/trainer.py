"""The training loop of ``recipes/train.py``, top to bottom in :meth:`Trainer.run`.

Per collector batch (``[num_envs, frames_per_batch / num_envs]`` from TorchRL's collectors over
the batched env, in this process or in a simulator process that collects the next batch while
this one learns, see :mod:`.collection`; uniform random actions for the first
``init_random_frames``, or with ``collector.init_policy=heuristic`` the task's scripted controller
in this process before the collector starts, see :mod:`.warmup`):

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
from torchrl.record.loggers import generate_exp_name

from .. import keys
from ..modules.observation_norm import fit_observation_norm, has_observation_norm, is_fitted
from ..objectives.behaviour_cloning import DEMONSTRATION_KEY
from . import checkpoint as ckpt
from .algorithms import Algorithm, make_algorithm
from .baselines import load_baselines
from .collection import (TrainingEnvFactory, copy_for_acting, make_collector, resolve_mode,
                         session_seed, simulator_threads)
from .config import CONFIG_FILE, DETERMINISTIC, LEARNING_CURVE_FILE, ON_POLICY, ROLLOUT_FILE, SUMMARY_FILE, validate_config
from .environment import EnvSpecs, episode_length, fluid_env, is_gym_env, make_env, specs_from_config
from .evaluation import EvalResult, run_episodes, save_gif
from .exploration import make_exploration
from .interrupt import StopRequest
from .loggers import RunLogger
from .plots import plot_learning_curve
from .ray_collection import WorkerLost
from .replay import make_replay_buffer, storable_rows
from .run_lock import RunDirLock
from .seeding import (env_rng_state, global_rng_state, module_generators, seed_everything, set_env_rng_state,
                      set_global_rng_state)
from .tables import jsonable, paper_metrics
from .warmup import behaviour_cloning, heuristic_warmup_collector, scripted_controller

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
    # throughput once learning has started (evaluations and checkpoints excluded)
    learning_frames: int = 0  #: frames of the batches collected after learning started
    learning_updates: int = 0  #: updates run on them
    learning_wall_s: float = 0.0  #: wall time they took (waiting for the batch + learning)
    sim_s: float = 0.0  #: simulator time of every batch (the envs' ``sim_seconds``)
    learn_s: float = 0.0  #: time spent in updates


def make_reward_baseline(cfg: DictConfig):
    """The reward relabelling of ``fedg.baseline`` (Fig. 13's CL and reward merge), or None: a
    function of the sampled rows and the frames collected so far."""
    from ..data import CurriculumReward, RewardMerge

    baseline = cfg.fedg.get("baseline", None)
    if baseline == "curriculum":
        return CurriculumReward(int(cfg.collector.total_frames), float(cfg.fedg.switch_fraction))
    if baseline == "reward_merge":
        return RewardMerge(float(cfg.fedg.subgoal_weight))
    return None


class Trainer:
    """Everything of one run, built from a finalized train config (see :mod:`.config`).

    ``on_batch(trainer)`` (optional) is called after each batch's updates (tests use it to send
    a signal at a known point); ``trainer.collector`` is the collector of the running session.
    """

    def __init__(self, cfg: DictConfig, on_batch: Optional[Callable[["Trainer"], None]] = None) -> None:
        validate_config(cfg)
        self.cfg = cfg
        self.on_batch = on_batch
        self.collector = None
        self.run_dir = Path(cfg.run_dir)
        resuming = cfg.get("resume") is not None
        if not resuming and ckpt.list_checkpoints(self.run_dir):
            raise FileExistsError(f"run_dir={str(self.run_dir)!r} already holds a run with checkpoints; continue it "
                                  f"with resume={self.run_dir} or choose another run_dir")
        self._lock = RunDirLock(self.run_dir)  # held until the end of run()
        for partial in ckpt.remove_partial_checkpoints(self.run_dir):
            log.warning("removed %s, a checkpoint a stopped process had not finished writing", partial)
        try:
            self._build(resuming)
        except BaseException:
            self._lock.release()
            raise

    def _build(self, resuming: bool) -> None:
        cfg = self.cfg
        torch.set_num_threads(int(cfg.torch_threads))
        self.mode = resolve_mode(cfg.collector, on_policy=cfg.algo.family == ON_POLICY,
                                 torch_threads=int(cfg.torch_threads))
        self.sim_threads = simulator_threads(cfg.threads, mode=self.mode, torch_threads=int(cfg.torch_threads))
        if not is_gym_env(cfg.env):
            from ..sim import init_taichi
            from ..sim.runtime import current_runtime

            # async and ray: this process only simulates the evaluation episodes, on the learner's
            # cores (a process whose Taichi already runs, e.g. a notebook or a test session, keeps it)
            local_threads = self.sim_threads
            if self.mode in ("async", "ray"):
                local_threads = None if current_runtime() is not None else int(cfg.torch_threads)
            init_taichi(cfg.arch, local_threads, fast_compile=bool(cfg.fast_compile))
        self.run_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(cfg, self.run_dir / CONFIG_FILE, resolve=True)
        # first, so that a missing logging backend fails before the envs are built
        self.logger = RunLogger(cfg.logger, self.run_dir, generate_exp_name(cfg.algo.name, cfg.env_name))
        seed_everything(int(cfg.seed))

        col = cfg.collector
        self.episode_length = episode_length(cfg.env)
        # async and ray: the simulator processes build the training envs (TrainingEnvFactory)
        self.env = (make_env(cfg, num_envs=col.num_envs, seed=int(cfg.seed), device=cfg.device, timed=True)
                    if self.mode == "sync" else None)
        self.eval_env = make_env(cfg, num_envs=min(cfg.eval.num_envs, cfg.eval.episodes),
                                 seed=int(cfg.seed) + EVAL_SEED_OFFSET, device=cfg.device)
        self.specs = (EnvSpecs.from_env(self.env, self.episode_length) if self.env is not None
                      else specs_from_config(cfg))
        self.init_policy = cfg.collector.get("init_policy", "random")  # checked by validate_config
        if self.init_policy == "heuristic":  # the task must have one: fail before any simulation
            scripted_controller(self.eval_env, cfg.env_name)
        # algo.bc_weight > 0: every row carries the demonstration flag, True on the warm-up's
        self.flags_demonstrations = behaviour_cloning(cfg, self.init_policy)
        self.algorithm: Algorithm = make_algorithm(cfg, self.specs)
        self._build_policy()
        self._build_replay()
        self.counters = Counters()
        self._session_start, self._session_wall = time.perf_counter(), 0.0
        self.last_eval: Optional[EvalResult] = None
        self.latest: Dict[str, float] = {}
        self.checkpoint_path: Optional[Path] = None
        self._obs_norm_pending: Optional[bool] = None  # decided at the first batch (after a restore)
        if resuming:
            self._restore()
        else:
            self.logger.log_hparams(cfg)

    # -- construction ---------------------------------------------------------------------------
    def _build_policy(self) -> None:
        baseline = self.cfg.fedg.get("baseline", None)
        if (self.cfg.fedg.enabled or baseline) and not self.specs.has_subgoal_reward:
            what = "fedg=on" if self.cfg.fedg.enabled else f"fedg.baseline={baseline}"
            raise ValueError(f"{what} needs a task with a sub-goal region (its subgoal_reward); env "
                             f"{self.cfg.env_name!r} defines none (no 2D fluid task does; env=pendulum_subgoal is a "
                             f"sanity task with one)")
        self.reward_baseline = make_reward_baseline(self.cfg)
        self.policy, self.noise, self.selector = self._exploring(self.algorithm.policy, int(self.cfg.seed))

    def _exploring(self, core, seed: int) -> tuple:
        """``(policy, noise, selector)``: ``core`` with FEDG's guide selection (fedg=on) and the
        exploration noise (deterministic actors; SAC and PPO explore by sampling) around it."""
        cfg = self.cfg
        acting, selector, noise = core, None, None
        if cfg.fedg.enabled:
            from ..modules import FEDGGuideSelector

            selector = FEDGGuideSelector(acting, cfg.fedg.guide_prob, subgoal_atol=self.specs.fedg_subgoal_atol(cfg.fedg),
                                         seed=seed)
            acting = selector
        if self.algorithm.family == DETERMINISTIC:
            noise = make_exploration(cfg.exploration, self.specs.action_spec, self.episode_length, seed=seed)
            acting = TensorDictSequential(acting, noise)
        return acting, noise, selector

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
        self.builder = NStepTransitionBuilder(self.algorithm.num_steps,
                                              following_root_keys=self.algorithm.following_root_keys)
        if cfg.fedg.enabled:
            self.buffers[GUIDE_BUFFER] = make_replay_buffer(cfg.replay, device=cfg.device, scratch_dir=scratch / GUIDE_BUFFER)
            self.router = FEDGRouter(subgoal_atol=self.specs.fedg_subgoal_atol(cfg.fedg),
                                     subgoal_terminates=cfg.fedg.subgoal_terminates)
            self.sampler = MixedReplaySampler(self.buffers[TASK_BUFFER], self.buffers[GUIDE_BUFFER],
                                              ratio=tuple(cfg.fedg.ratio),
                                              batch_per_buffer=bool(cfg.fedg.get("batch_per_buffer", False)))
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
            "env_rng": None if self.env is None else env_rng_state(self.env),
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
        dropped = self.logger.discard_after(self.counters.frames)
        if dropped:
            log.info("dropped %d log lines past the checkpoint's %d frames (a killed session's)", dropped,
                     self.counters.frames)
        if self.builder is not None and state["builder"] is not None:
            self.builder.load_state_dict(state["builder"])
            # the envs restart with fresh episodes: the pending rows end here, as at a time limit
            rows = self.builder.flush()
            if rows is not None:
                self._store(rows)
        set_global_rng_state(state["rng"])
        if self.env is not None:
            set_env_rng_state(self.env, state["env_rng"])
        self.checkpoint_path = path
        log.info("resumed %s at %d frames, %d updates", path, self.counters.frames, self.counters.updates)

    # -- data -----------------------------------------------------------------------------------
    def _store(self, rows: TensorDictBase) -> None:
        if not rows.numel():
            return
        if self.router is not None:
            self.router.extend(rows, self.buffers[TASK_BUFFER], self.buffers[GUIDE_BUFFER])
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
        out = {"train/episode_return": nxt.get(keys.EPISODE_REWARD).reshape(batch.shape)[done].float().mean().item(),
               "train/episode_length": nxt.get(keys.STEP_COUNT).reshape(batch.shape)[done].float().mean().item()}
        if keys.METRICS in nxt.keys():
            for key, value in nxt.get(keys.METRICS).items():
                out[f"train/metrics/{key}"] = value.reshape(batch.shape)[done].float().mean().item()
        return out

    # -- learning -------------------------------------------------------------------------------
    def _updates_due(self) -> int:
        """Updates owed after ``frames`` frames: a function of frames only (resumes catch up)."""
        starts = int(self.cfg.optim.learning_starts)
        if self.counters.frames < starts:
            return 0
        return int(math.floor((self.counters.frames - starts) * float(self.cfg.optim.utd_ratio))) - self.counters.updates

    def _fit_observation_norm(self, batch: TensorDictBase) -> None:
        """``network.obs_norm``: once ``optim.learning_starts`` frames are in, fit the networks'
        observation statistics from every frame so far (off-policy: the replay, i.e. the
        warm-up's random-action frames; PPO: its first batch) and freeze them. A run resumed
        after the fit keeps the checkpoint's."""
        if self._obs_norm_pending is None:
            self._obs_norm_pending = has_observation_norm(self.algorithm.loss) and not is_fitted(self.algorithm.loss)
        if not self._obs_norm_pending:
            return
        if self.algorithm.on_policy:
            observations = batch.get(keys.OBSERVATION)
        else:
            if self.counters.frames < int(self.cfg.optim.learning_starts):
                return
            observations = torch.cat([b[:len(b)].get(keys.OBSERVATION).reshape(-1, self.specs.observation_dim)
                                      for b in self.buffers.values() if len(b)])
        observations = observations.reshape(-1, self.specs.observation_dim)
        fit_observation_norm(self.algorithm.loss, observations)
        self._obs_norm_pending = False
        log.info("observation statistics fitted from %d frames (network.obs_norm)", observations.shape[0])

    def _learn(self, batch: TensorDictBase, stop: StopRequest) -> Dict[str, float]:
        # TorchRL's batched envs change torch's thread count when their workers stop or start
        # (SerialEnv.close adds its workers' threads back): re-apply ours before the heavy part
        torch.set_num_threads(int(self.cfg.torch_threads))
        self._fit_observation_norm(batch)
        if self.algorithm.on_policy:
            start = time.perf_counter()
            if self.reward_baseline is not None:
                batch = self.reward_baseline(batch, self.counters.frames)
            out = self.algorithm.update_on_policy(batch)
            self.counters.updates = self.algorithm.num_updates
            self.counters.learn_s += time.perf_counter() - start
            return out
        sums: Dict[str, float] = {}
        counts: Dict[str, int] = {}
        batch_size = int(self.cfg.optim.batch_size)
        start = time.perf_counter()
        for _ in range(self._updates_due()):
            if stop.requested:
                break
            rows = self.sampler.sample(batch_size)
            if self.reward_baseline is not None:
                rows = self.reward_baseline(rows, self.counters.frames)
            out = self.algorithm.update(rows)
            self.counters.updates += 1
            for k, v in out.items():
                sums[k] = sums.get(k, 0.0) + v
                counts[k] = counts.get(k, 0) + 1
        self.counters.learn_s += time.perf_counter() - start
        return {k: sums[k] / counts[k] for k in sums}

    @staticmethod
    def _sim_seconds(batch: TensorDictBase) -> float:
        key = ("next", keys.SIM_SECONDS)
        return float(batch.get(key).sum()) if key in batch.keys(True) else 0.0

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

    def _collector(self):
        cfg, col = self.cfg, self.cfg.collector
        remaining = int(col.total_frames) - self.counters.frames
        random_frames = 0 if self.algorithm.on_policy else max(0, int(col.init_random_frames) - self.counters.frames)
        if self.algorithm.on_policy and col.init_random_frames:
            log.info("algo=%s is on-policy: collector.init_random_frames=%d is ignored", cfg.algo.name,
                     col.init_random_frames)
        common = dict(frames_per_batch=int(col.frames_per_batch), total_frames=remaining, random_frames=random_frames)
        if self.mode == "sync":
            return make_collector(mode="sync", env=self.env, env_factory=None, policy=self.policy, **common)
        # the simulator process acts with a copy of the policy; a resumed session draws new episodes
        seed = session_seed(int(cfg.seed), self.counters.frames)
        if self.mode == "ray":
            return self._ray_collector(seed, common)
        acting, core = copy_for_acting(self.algorithm.policy, lambda c: self._exploring(c, seed)[0])
        factory = TrainingEnvFactory(OmegaConf.to_container(cfg, resolve=True), int(col.num_envs), seed,
                                     self.sim_threads)
        return make_collector(mode="async", env=None, env_factory=factory, policy=None, acting_policy=acting,
                              acting_core=core, trained_policy=self.algorithm.policy, **common)

    def _learner_batch(self) -> int:
        """Frames per batch the learner receives (Ray: one batch from every worker)."""
        from .ray_collection import learner_batch_frames

        return learner_batch_frames(self.cfg.collector) if self.mode == "ray" else int(self.cfg.collector.frames_per_batch)

    def _warmup_collector(self):
        """``collector.init_policy=heuristic``: the collector of the warm-up frames still to come
        (:mod:`.warmup`; Ray: whole learner batches, as its random warm-up), else None."""
        from .ray_collection import random_frames_of_workers

        col, c = self.cfg.collector, self.counters
        if self.init_policy != "heuristic" or c.frames >= int(col.init_random_frames):
            return None
        batch = self._learner_batch()
        frames = random_frames_of_workers(int(col.init_random_frames) - c.frames, batch)
        # a resumed session draws new episodes, as the simulator processes do
        return heuristic_warmup_collector(self.cfg, frames=frames, frames_per_batch=batch,
                                          seed=session_seed(int(self.cfg.seed), c.frames))

    def _batches(self):
        """The batches of the rest of the run: the heuristic warm-up's (if any), then the run
        collector's; ``self.collector`` is the one collecting (on_batch hooks may reach it).
        Closing the generator shuts that collector down."""
        # (collector factory, whether it owns its env, whether its episodes end with it, whether
        # a demonstrator acts in it)
        stages = ((self._warmup_collector, True, True, True), (self._collector, self.mode == "async", False, False))
        for make, owns_env, episodes_end, demonstrates in stages:
            collector = make()
            if collector is None:
                continue
            self.collector = collector
            try:
                for batch in collector:
                    if self.flags_demonstrations:
                        batch.set(DEMONSTRATION_KEY, torch.full(batch.batch_size, demonstrates, dtype=torch.bool))
                    yield batch
            finally:
                # sync: the env's generators go into the last checkpoint; async: the worker closes its env
                collector.shutdown(close_env=owns_env)
            if episodes_end and self.builder is not None:
                # the run's collector starts new episodes: the warm-up's end here, as at a time limit
                rows = self.builder.flush()
                if rows is not None:
                    self._store(rows)

    def _ray_collector(self, seed: int, common: dict):
        """Ray workers (:mod:`.ray_collection`), each with its env and acting policy seeded apart."""
        from .ray_collection import learner_batch_frames, make_ray_collector, random_frames_of_workers, worker_seeds

        cfg, col = self.cfg, self.cfg.collector
        container = OmegaConf.to_container(cfg, resolve=True)
        factories, acting = [], []
        for worker_seed in worker_seeds(seed, int(col.workers)):
            policy, _ = copy_for_acting(self.algorithm.policy, lambda c: self._exploring(c, worker_seed)[0])
            acting.append(policy)
            factories.append(TrainingEnvFactory(container, int(col.num_envs), worker_seed, int(col.cpus_per_worker)))
        batch = learner_batch_frames(col)
        common = dict(common, frames_per_batch=batch, random_frames=random_frames_of_workers(common["random_frames"], batch))
        return make_ray_collector(collector_cfg=col, env_factories=factories, acting_policies=acting,
                                  trained_policy=self.policy, **common)

    def run(self) -> dict:
        """Train to ``collector.total_frames`` (or until a stop signal); return the summary.
        The run directory's lock is released at the end, however the run ends."""
        try:
            return self._run()
        finally:
            self._lock.release()

    def _run(self) -> dict:
        from tqdm.auto import tqdm

        cfg, c = self.cfg, self.counters
        total = int(cfg.collector.total_frames)
        self._session_start, self._session_wall = time.perf_counter(), c.wall_clock_s
        session_frames, session_start = 0, time.perf_counter()
        with StopRequest() as stop:
            self.stop = stop
            if c.frames < total:
                batches = self._batches()
                bar = tqdm(total=total, initial=c.frames, unit="frame", disable=not cfg.progress_bar, dynamic_ncols=True,
                           desc=f"{cfg.algo.name} {cfg.env_name}")
                batch_start = time.perf_counter()
                learning_starts = int(cfg.optim.learning_starts)
                try:
                    for batch in batches:
                        learning = c.frames >= learning_starts or self.algorithm.on_policy
                        updates_before = c.updates
                        c.frames += batch.numel()
                        c.batches += 1
                        session_frames += batch.numel()
                        c.sim_s += self._sim_seconds(batch)
                        scalars = self._episode_stats(batch)
                        if self.builder is not None:
                            self._store(self.builder(storable_rows(batch)))
                        scalars.update(self._learn(batch, stop))
                        now = time.perf_counter()
                        if learning:
                            c.learning_frames += batch.numel()
                            c.learning_updates += c.updates - updates_before
                            c.learning_wall_s += now - batch_start
                        scalars.update({"train/fps": batch.numel() / max(now - batch_start, 1e-9),
                                        "train/updates": c.updates, "train/replay_size": self.replay_size(),
                                        "wall_clock_s": self._wall_clock()})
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
                        batch_start = time.perf_counter()  # evaluations and checkpoints are not throughput
                        if stop.requested or c.frames >= total:
                            break
                except WorkerLost as err:
                    # every counted batch is learnt from: keep them, and say how to go on
                    path = self.save_checkpoint()
                    raise WorkerLost(err.worker, err.workers, err.cause,
                                     then=f"checkpoint {path} at {c.frames} frames: continue with "
                                          f"resume={self.run_dir}") from err.cause
                finally:
                    bar.close()
                    batches.close()  # shuts the running collector down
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
            plot_learning_curve(self.run_dir, self.run_dir / LEARNING_CURVE_FILE, title=f"{cfg.algo.name} on {cfg.env_name}",
                                baselines=summary.get("baselines"))
        if self.logger.dashboards and cfg.logger.get("media", False) and not interrupted:
            self._log_media(summary)
        self.logger.close()
        for env in (self.env, self.eval_env):
            if env is not None and not env.is_closed:
                env.close(raise_if_closed=False)
        if interrupted:
            log.warning("stopped by %s at %d frames; continue with resume=%s", stop.signal_name, c.frames, self.run_dir)
        return summary

    def _log_media(self, summary: dict) -> None:
        """The learning curve, the final evaluation's table and (fluid envs) one rendered
        episode of the final policy (``<run_dir>/rollout.gif``) into the dashboard."""
        cfg = self.cfg
        images = {"learning_curve": self.run_dir / LEARNING_CURVE_FILE} if cfg.plot else {}
        rows = [[column, stat.get("mean"), stat.get("std")] for column, stat in summary.get("paper_metrics", {}).items()]
        tables = {"evaluation": (["column", "mean", "std"], rows)} if rows else {}
        videos = {}
        if self.logger.takes_video and fluid_env(self.eval_env) is not None:
            result = run_episodes(self.eval_env, self.policy, 1, max_steps=self.episode_length,
                                  gamma=float(cfg.optim.gamma), render_width=int(cfg.logger.video_width),
                                  frame_every=int(cfg.logger.video_every))
            if result.frames:
                videos["rollout"] = save_gif(result.frames, self.run_dir / ROLLOUT_FILE, cfg.logger.fps)
        self.logger.log_media(self.counters.frames, images=images, tables=tables, videos=videos,
                              fps=int(cfg.logger.fps))

    def policy_lag_frames(self) -> int:
        """Frames collected by a policy older than the trained one: one batch (async, ray), or 0."""
        from .ray_collection import learner_batch_frames

        col = self.cfg.collector
        if self.mode == "ray":
            return learner_batch_frames(col)
        return int(col.frames_per_batch) if self.mode == "async" else 0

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
            "collector_mode": self.mode,
            "policy_lag_frames": self.policy_lag_frames(),
            "collector_workers": int(cfg.collector.workers) if self.mode == "ray" else 1,
            "frames_per_s": round(c.learning_frames / c.learning_wall_s, 2) if c.learning_wall_s > 0 else None,
            "updates_per_s": round(c.learning_updates / c.learning_wall_s, 2) if c.learning_wall_s > 0 else None,
            "sim_s": round(c.sim_s, 2), "learn_s": round(c.learn_s, 2),
        }
        baselines = load_baselines(cfg.env_name, None if is_gym_env(cfg.env) else cfg.env.quality)
        if baselines:
            out["baselines"] = baselines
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
