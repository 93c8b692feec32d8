"""Deterministic evaluation episodes on a (batched) env: returns, lengths, the task metrics of
each episode's last step, the estimation bias of the value estimate, and optionally frames.

Estimation bias (paper Fig. 6): along every evaluation episode, ``Q(s_t, a_t)`` minus the
discounted Monte-Carlo return ``G_t = Σ_{k ≥ 0} γ^k r_{t+k}`` to the end of the episode; less
than 0 is under-estimation. ``G_t`` stops at the episode's end (time limits included), so the
bias of the last steps of a truncated episode is biased upwards, as in the paper's measure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from .. import keys
from .environment import fluid_env


@dataclass
class EvalResult:
    """Per-episode results (arrays of length ``episodes``)."""

    returns: np.ndarray
    lengths: np.ndarray
    metrics: Dict[str, np.ndarray]  #: last-step task metrics
    #: per metric, the step (1-based) at which it first reached its last-step value; the episode's
    #: length where that value is 0 (nothing reached). Table 1's #Steps of squeeze_target_balls.
    reach_steps: Dict[str, np.ndarray] = field(default_factory=dict)
    q_bias: Optional[np.ndarray] = None  #: per episode, mean over its steps of Q - G
    q_bias_initial: Optional[np.ndarray] = None  #: Q(s_0, a_0) - G_0
    q_values: Optional[np.ndarray] = None  #: per episode, mean Q
    mc_returns: Optional[np.ndarray] = None  #: per episode, mean G_t
    frames: List[np.ndarray] = field(default_factory=list)  #: RGB frames of env 0's first episode

    @property
    def episodes(self) -> int:
        return len(self.returns)

    def scalars(self, prefix: str = "eval/") -> Dict[str, float]:
        """Means (and the return's std) to log."""
        out = {f"{prefix}return": float(self.returns.mean()), f"{prefix}return_std": float(self.returns.std()),
               f"{prefix}episode_length": float(self.lengths.mean())}
        out.update({f"{prefix}metrics/{k}": float(v.mean()) for k, v in self.metrics.items()})
        if self.q_bias is not None:
            out.update({f"{prefix}q_bias": float(self.q_bias.mean()), f"{prefix}q_bias_initial": float(self.q_bias_initial.mean()),
                        f"{prefix}q_estimate": float(self.q_values.mean()), f"{prefix}mc_return": float(self.mc_returns.mean())})
        return out


def save_gif(frames, path, fps: float):
    """Rendered frames (``[H, W, 3]`` arrays or tensors) as a looping GIF at ``fps``."""
    import imageio.v2 as imageio

    imageio.mimsave(path, [np.asarray(f) for f in frames], duration=1.0 / fps, loop=0)
    return path


def discounted_returns(rewards: torch.Tensor, gamma: float) -> torch.Tensor:
    """``G[t] = Σ_k γ^k r[t+k]`` along dim 0 of ``rewards`` ``[T, ...]`` (zero past the end)."""
    out = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = rewards[t] + gamma * running
        out[t] = running
    return out


def _rollout_round(env: EnvBase, policy, max_steps: int, q_fn, render_width, frame_every):
    """One batch of episodes (one per sub-env), stepping until every sub-env is done once."""
    batch = env.batch_size.numel()
    rewards, dones, qs, frames = [], [], [], []
    metric_steps: Dict[str, list] = {}
    render_env = fluid_env(env) if render_width else None
    td = env.reset()
    done_once = torch.zeros(batch, dtype=torch.bool)
    for t in range(max_steps):
        td = policy(td)
        if q_fn is not None:
            qs.append(q_fn(td).reshape(batch).float().cpu())
        td = env.step(td)
        nxt = td.get("next")
        rewards.append(nxt.get("reward").reshape(batch).float().cpu())
        done = nxt.get("done").reshape(batch).cpu()
        dones.append(done)
        if keys.METRICS in nxt.keys():
            for key, value in nxt.get(keys.METRICS).items():
                metric_steps.setdefault(key, []).append(value.reshape(batch).float().cpu())
        if render_env is not None and (t % frame_every == 0 or bool(done[0])) and not bool(done_once[0]):
            frames.append(render_env.render(render_width)[0].numpy())
        done_once |= done
        if bool(done_once.all()):
            break
        # no auto-reset: a sub-env that is done keeps stepping until all are, its steps are ignored
        td = step_mdp(td)
    return rewards, dones, qs, metric_steps, frames


def run_episodes(env: EnvBase, policy: Callable[[TensorDictBase], TensorDictBase], episodes: int, *,
                 max_steps: int, gamma: float = 0.99, q_fn: Optional[Callable] = None,
                 render_width: Optional[int] = None, frame_every: int = 1,
                 exploration_type: ExplorationType = ExplorationType.DETERMINISTIC) -> EvalResult:
    """Run ``episodes`` episodes of ``policy`` on ``env`` in rounds of ``env``'s batch size.

    ``q_fn(td) -> [batch]`` (optional) gives the value estimate of the state and the action the
    policy just wrote; ``render_width`` records frames of the first sub-env's first episode.
    """
    batch = env.batch_size.numel()
    rounds = math.ceil(episodes / batch)
    returns, lengths, q_bias, q_bias0, q_mean, g_mean, all_frames = [], [], [], [], [], [], []
    metrics: Dict[str, list] = {}
    reach: Dict[str, list] = {}
    with set_exploration_type(exploration_type), torch.no_grad():
        for r in range(rounds):
            width = render_width if r == 0 else None
            rewards, dones, qs, metric_steps, frames = _rollout_round(env, policy, max_steps, q_fn, width, frame_every)
            all_frames.extend(frames)
            reward = torch.stack(rewards)  # [T, B]
            done = torch.stack(dones)
            steps = reward.shape[0]
            # the step where each sub-env's first episode ends (the last step if none ended)
            ended = done.any(0)
            last = torch.where(ended, done.float().argmax(0), torch.full((batch,), steps - 1))
            inside = torch.arange(steps)[:, None] <= last[None, :]  # [T, B]
            reward = torch.where(inside, reward, torch.zeros_like(reward))
            returns.append(reward.sum(0))
            lengths.append(last + 1)
            idx = torch.arange(batch)
            for key, values in metric_steps.items():
                values = torch.stack(values)  # [T, B]
                final = values[last, idx]
                reached = (values == final[None, :]) & inside
                first = torch.where(final != 0, reached.float().argmax(0) + 1, last + 1)
                metrics.setdefault(key, []).append(final)
                reach.setdefault(key, []).append(first)
            if qs:
                q = torch.stack(qs)
                g = discounted_returns(reward, gamma)
                n = inside.sum(0).float()
                q_bias.append(torch.where(inside, q - g, torch.zeros_like(q)).sum(0) / n)
                q_bias0.append(q[0] - g[0])
                q_mean.append(torch.where(inside, q, torch.zeros_like(q)).sum(0) / n)
                g_mean.append(torch.where(inside, g, torch.zeros_like(g)).sum(0) / n)
    cut = lambda parts: torch.cat(parts)[:episodes].numpy()
    return EvalResult(
        returns=cut(returns), lengths=cut(lengths).astype(np.int64),
        metrics={k: cut(v) for k, v in metrics.items()},
        reach_steps={k: cut(v).astype(np.int64) for k, v in reach.items()},
        q_bias=cut(q_bias) if q_bias else None, q_bias_initial=cut(q_bias0) if q_bias0 else None,
        q_values=cut(q_mean) if q_mean else None, mc_returns=cut(g_mean) if g_mean else None,
        frames=all_frames,
    )
