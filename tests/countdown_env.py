"""A batched toy TorchRL env for tests of collectors, replay rows and exploration: sub-env i
terminates after its own horizon of 3 + i steps (partial auto-resets in a rollout); its
observation is the step count t and its reward ``sum(action) + t``."""

import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase


class CountdownEnv(EnvBase):
    def __init__(self, num_envs: int = 3, action_dim: int = 1):
        super().__init__(batch_size=torch.Size([num_envs]))
        b = self.batch_size
        self.horizon = torch.arange(3, 3 + num_envs)
        self.observation_spec = Composite(observation=Unbounded(shape=(*b, 1)), shape=b)
        self.action_spec = Bounded(-1.0, 1.0, shape=(*b, action_dim))
        self.reward_spec = Unbounded(shape=(*b, 1))
        flag = lambda: Categorical(2, shape=(*b, 1), dtype=torch.bool)
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=b)
        self._t = torch.zeros(num_envs, dtype=torch.long)

    def _reset(self, td, **kwargs):
        if td is not None and "_reset" in td.keys():
            mask = td.get("_reset").reshape(-1)
        else:
            mask = torch.ones_like(self._t, dtype=torch.bool)
        self._t = torch.where(mask, torch.zeros_like(self._t), self._t)
        z = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        return TensorDict(observation=self._t[:, None].float(), done=z, terminated=z.clone(), truncated=z.clone(),
                          batch_size=self.batch_size)

    def _step(self, td):
        self._t = self._t + 1
        term = (self._t >= self.horizon)[:, None]
        reward = td["action"].sum(-1, keepdim=True) + self._t[:, None]
        return TensorDict(observation=self._t[:, None].float(), reward=reward, done=term, terminated=term.clone(),
                          truncated=torch.zeros_like(term), batch_size=self.batch_size)

    def _set_seed(self, seed):
        return seed
