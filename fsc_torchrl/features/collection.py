"""Roll out random and scripted policies on a batched env and store its velocity fields.

Each round resets every env of the batch, draws one policy per env (``heuristic``: the task
family's scripted policy plus Gaussian action noise; ``random``: uniform actions held for a few
steps, so the fluid gets pushed rather than shaken) and runs ``steps_per_episode`` control
steps, keeping every ``frame_every``-th ``fluid_velocity`` frame. Everything a round draws is
seeded by ``(seed, round)``, so a resumed collection produces the rounds it would have produced
uninterrupted. Frames of an env whose simulation blew up are dropped from then on.
"""

import time
from dataclasses import asdict, dataclass, field
from typing import Dict, Optional

import numpy as np
import torch
from tqdm.auto import tqdm

from .dataset import SPLITS, FieldStore, is_validation_episode

POLICIES = ("heuristic", "random")


@dataclass
class CollectionSettings:
    """What to collect (all counts are per env unless said otherwise)."""

    episodes: int = 16  #: episodes in total (rounded up to whole rounds of num_envs)
    steps_per_episode: Optional[int] = None  #: control steps per episode; None: the task's max_steps
    frame_every: int = 2  #: keep one frame every this many control steps (frames are correlated)
    policy_weights: Dict[str, float] = field(default_factory=lambda: {"heuristic": 0.5, "random": 0.5})
    heuristic_noise: float = 0.3  #: std of the Gaussian noise on heuristic actions (actions in [-1, 1])
    random_hold_steps: int = 4  #: a random action is held for this many control steps
    val_fraction: float = 0.2  #: fraction of episodes in the validation split
    seed: int = 0

    def __post_init__(self):
        for name in ("episodes", "frame_every", "random_hold_steps"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.steps_per_episode is not None and (int(self.steps_per_episode) != self.steps_per_episode
                                                   or self.steps_per_episode < 1):
            raise ValueError(f"steps_per_episode must be a positive integer or None, got {self.steps_per_episode!r}")
        unknown = sorted(set(self.policy_weights) - set(POLICIES))
        weights = [float(self.policy_weights.get(p, 0.0)) for p in POLICIES]
        if unknown or min(weights) < 0 or sum(weights) <= 0:
            raise ValueError(f"policy_weights must give non-negative weights to {list(POLICIES)} (not all 0), "
                             f"got {dict(self.policy_weights)}")
        if self.heuristic_noise < 0:
            raise ValueError(f"heuristic_noise must be >= 0, got {self.heuristic_noise!r}")
        is_validation_episode(0, self.seed, self.val_fraction)  # validates val_fraction

    def to_dict(self) -> dict:
        d = asdict(self)
        d["policy_weights"] = {p: float(self.policy_weights.get(p, 0.0)) for p in POLICIES}
        return d


def collect_fields(env, store: FieldStore, settings: CollectionSettings, progress: bool = True) -> dict:
    """Collect rounds into ``store`` until ``settings.episodes`` episodes are stored; returns a summary.

    ``env``: a :class:`~fsc_torchrl.envs.FluidSolidEnv` (its batch is one round).
    """
    from ..envs.heuristics import make_heuristic

    n_envs, action_dim = env.num_envs, env.action_spec.shape[-1]
    rounds = -(-settings.episodes // n_envs)
    steps = min(settings.steps_per_episode or env.task.max_steps, env.task.max_steps)
    weights = np.array([settings.policy_weights.get(p, 0.0) for p in POLICIES], dtype=float)
    heuristic = make_heuristic(env)
    mask = store.mask
    start = store.rounds_done
    bar = tqdm(total=rounds * steps, initial=min(start, rounds) * steps, unit="step", disable=not progress,
               desc=f"collect {store.env}")
    t0, outside_mask = time.perf_counter(), 0
    for r in range(start, rounds):
        t_round = time.perf_counter()
        rng = np.random.default_rng([settings.seed, r])
        env.set_seed(int(rng.integers(2**31)))
        episodes = r * n_envs + np.arange(n_envs)
        kinds = rng.choice(len(POLICIES), size=n_envs, p=weights / weights.sum())
        split = np.array(["val" if is_validation_episode(e, settings.seed, settings.val_fraction) else "train"
                          for e in episodes])
        kept = {s: [] for s in SPLITS}
        alive = np.ones(n_envs, dtype=bool)

        def record(td):
            nonlocal outside_mask
            field_ = td["fluid_velocity"].cpu().numpy()
            ok = alive & np.isfinite(field_).reshape(n_envs, -1).all(1)
            outside_mask += int((field_[ok][..., ~mask] != 0).any(axis=(-1, -2)).sum()) if ok.any() else 0
            for i in np.flatnonzero(ok):
                kept[split[i]].append(field_[i])

        td = env.reset()
        record(td)
        random_action = np.zeros((n_envs, action_dim))
        for t in range(steps):
            if t % settings.random_hold_steps == 0:
                random_action = rng.uniform(-1.0, 1.0, (n_envs, action_dim))
            scripted = heuristic.actions() + settings.heuristic_noise * rng.standard_normal((n_envs, action_dim))
            action = np.where((kinds == POLICIES.index("heuristic"))[:, None], scripted, random_action)
            td.set("action", torch.as_tensor(np.clip(action, -1.0, 1.0), dtype=torch.float32, device=env.device))
            td = env.step(td)["next"]
            # a terminated episode (a 2D task's blow-up, a balance body out of bounds) records no more frames
            alive &= ~td["terminated"].reshape(n_envs).cpu().numpy()
            if (t + 1) % settings.frame_every == 0:
                record(td)
            bar.update(1)
        frames = {s: np.stack(kept[s]) if kept[s] else np.zeros((0,) + store.field_shape, np.float32)
                  for s in SPLITS}
        store.write_round(r, frames, info={
            "episodes": episodes.tolist(), "policies": [POLICIES[k] for k in kinds], "splits": split.tolist(),
            "terminated_envs": int((~alive).sum()), "seconds": round(time.perf_counter() - t_round, 2)})
    bar.close()
    return {"rounds": store.rounds_done, "frames": {s: store.frames(s) for s in SPLITS},
            "seconds": round(time.perf_counter() - t0, 1), "frames_nonzero_outside_mask": outside_mask}
