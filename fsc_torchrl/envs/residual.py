"""Residual control: the policy corrects the task's scripted controller instead of replacing it.

With :class:`ResidualAction` on an env, the simulator receives ``clip(h(s) + scale * a, low, high)``
where ``h`` is the task's heuristic (:mod:`.heuristics`) evaluated on the current state and ``a``
the policy's action in the env's action box. The policy's own ``a`` stays in the TensorDict (and
so in the replay buffer): the critic learns Q(s, a) of the residual. This is residual policy
learning (Silver et al. 2018, "Residual Policy Learning"; Johannink et al. 2019): a zero residual
acts like the heuristic from the first frame, so exploration starts around a controller that
already solves part of the task, and ``scale`` bounds how far the learned part can move it.

The heuristic reads the solver (its geometry, the bodies, each env's step count) and keeps its
own per-env phase, restarted where an env's step count is 0; it is evaluated once per env step,
right before the simulator steps, exactly as when it acts alone.
"""

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from .base import FluidSolidEnv
from .heuristics import make_heuristic

#: the bases a residual can correct (``residual.base`` of the training config)
RESIDUAL_BASES = ("none", "heuristic")


def check_residual_scale(scale) -> float:
    """``scale`` as a float in (0, 2] (the action box's width); a ValueError naming it otherwise."""
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 < scale <= 2.0:
        raise ValueError(f"residual.scale must be in (0, 2] (action units), got {scale!r}")
    return float(scale)


class ResidualAction(Transform):
    """Adds ``scale`` x the policy's action to the task's heuristic action (clipped to the box).

    Args:
        env: the :class:`~fsc_torchrl.envs.FluidSolidEnv` under the transforms (the heuristic reads it).
        scale: residual scale in action units (the box is [-1, 1] per component), in (0, 2].
    """

    def __init__(self, env: FluidSolidEnv, scale: float):
        self.scale = check_residual_scale(scale)
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        self.heuristic = make_heuristic(env)
        spec = env.action_spec_unbatched
        self._low, self._high = spec.space.low, spec.space.high

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        residual = tensordict.get("action")
        base = torch.as_tensor(self.heuristic.actions(), dtype=residual.dtype, device=residual.device)
        low, high = self._low.to(residual.device), self._high.to(residual.device)
        # a non-finite residual stays non-finite, so the env's action check names it
        return tensordict.set("action", torch.clamp(base + self.scale * residual, low, high))
