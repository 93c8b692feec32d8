"""Sub-goal regions Omega for the gymnasium sanity tasks, so that FEDG (paper §4) can be exercised
end to end in about a minute, without a fluid simulator.

None of the 2D fluid tasks defines a sub-goal (the paper's sub-goals belong to the 3D balance,
transport and music tasks); a sanity task with a real one lets the trainer's FEDG path (guide
selection, routing into D and D_Omega, mixed batches) run on states inside and outside Omega.

``pendulum_upright`` (Pendulum-v1, observation ``[cos th, sin th, th_dot]``, th = 0 upright):
Omega is the pole within ``angle_rad`` of upright, ``r_Omega(s) = reward`` there and 0 elsewhere,
written as ``subgoal_reward`` like the fluid envs write theirs.
"""

from __future__ import annotations

import math

from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from .. import keys


class PendulumUprightSubgoal(Transform):
    """``subgoal_reward = reward * 1[cos th > cos(angle_rad)]`` from Pendulum's observation.

    Args:
        angle_rad: half-width of Omega around upright (rad), in (0, pi).
        reward: r_Omega inside Omega (the authors' sub-goal rewards are 0.05-scale indicators).
    """

    def __init__(self, angle_rad: float = 0.5, reward: float = 0.05) -> None:
        if not 0.0 < angle_rad < math.pi:
            raise ValueError(f"angle_rad must be in (0, pi), got {angle_rad!r}")
        if not (isinstance(reward, (int, float)) and math.isfinite(reward) and reward != 0):
            raise ValueError(f"reward must be a finite non-zero number (r_Omega != 0 marks Omega), got {reward!r}")
        super().__init__(in_keys=[keys.OBSERVATION], out_keys=[keys.SUBGOAL_REWARD])
        self.cos_limit = math.cos(float(angle_rad))
        self.reward = float(reward)

    def _subgoal(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get(keys.OBSERVATION)
        inside = obs[..., :1] > self.cos_limit
        return td.set(keys.SUBGOAL_REWARD, inside.to(obs.dtype) * self.reward)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._subgoal(next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._subgoal(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        obs = observation_spec[keys.OBSERVATION]
        observation_spec[keys.SUBGOAL_REWARD] = Unbounded(shape=(*obs.shape[:-1], 1), dtype=obs.dtype,
                                                          device=obs.device)
        return observation_spec


#: ``subgoal.kind`` of a gym env config -> its transform
GYM_SUBGOALS = {"pendulum_upright": PendulumUprightSubgoal}


def make_gym_subgoal(subgoal_cfg: dict) -> Transform:
    """The sub-goal transform of a gym env config's ``subgoal`` entry (``kind`` + its options)."""
    options = dict(subgoal_cfg)
    kind = options.pop("kind", None)
    if kind not in GYM_SUBGOALS:
        raise ValueError(f"unknown gym sub-goal {kind!r}; valid: {sorted(GYM_SUBGOALS)}")
    return GYM_SUBGOALS[kind](**options)
