"""Evaluation episodes and the paper's table columns on a scripted env (no simulator)."""

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from fsc_torchrl.training.evaluation import run_episodes
from fsc_torchrl.training.tables import paper_metrics

# good_in_net per step (rows) of 3 envs; every episode lasts 5 steps
GOOD = torch.tensor([[0, 0, 0], [1, 0, 0], [1, 2, 0], [2, 2, 0], [2, 2, 0]], dtype=torch.float32)
BAD = torch.tensor([[0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 1, 1], [0, 1, 1]], dtype=torch.float32)
EPISODE = GOOD.shape[0]


class ScriptedNetEnv(EnvBase):
    """Reward = good - bad in the net, metrics from the script above, done after 5 steps."""

    def __init__(self):
        super().__init__(batch_size=torch.Size([3]))
        col = lambda: Unbounded(shape=(3, 1))
        self.observation_spec = Composite(observation=Unbounded(shape=(3, 1)),
                                          metrics=Composite(good_in_net=col(), bad_in_net=col(), shape=(3,)),
                                          shape=(3,))
        self.action_spec = Bounded(-1.0, 1.0, shape=(3, 1))
        self.reward_spec = Unbounded(shape=(3, 1))
        flag = lambda: Categorical(2, shape=(3, 1), dtype=torch.bool)
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(3,))
        self.t = 0

    def _obs(self, t):
        row = min(t, EPISODE) - 1
        good, bad = (GOOD[row], BAD[row]) if row >= 0 else (torch.zeros(3), torch.zeros(3))
        return TensorDict({"observation": torch.full((3, 1), float(t)),
                           "metrics": TensorDict({"good_in_net": good[:, None], "bad_in_net": bad[:, None]}, [3])}, [3])

    def _reset(self, td=None, **kwargs):
        self.t = 0
        out = self._obs(0)
        out.update({k: torch.zeros(3, 1, dtype=torch.bool) for k in ("done", "terminated", "truncated")})
        return out

    def _step(self, td):
        self.t += 1
        out = self._obs(self.t)
        row = self.t - 1
        done = torch.full((3, 1), self.t >= EPISODE)
        out.update({"reward": (GOOD[row] - BAD[row])[:, None], "done": done, "terminated": torch.zeros_like(done),
                    "truncated": done.clone()})
        return out

    def _set_seed(self, seed):
        pass


def test_steps_to_the_goal_and_the_other_columns_by_hand():
    env = ScriptedNetEnv()
    result = run_episodes(env, lambda td: td.set("action", torch.zeros(3, 1)), 3, max_steps=10)
    np.testing.assert_array_equal(result.lengths, [5, 5, 5])
    np.testing.assert_array_equal(result.returns, (GOOD - BAD).sum(0).numpy())  # [6, 4, -4]
    np.testing.assert_array_equal(result.metrics["good_in_net"], [2, 2, 0])
    # the last good ball got in at step 4 (env 0) and step 3 (env 1); none in env 2: its length
    np.testing.assert_array_equal(result.reach_steps["good_in_net"], [4, 3, 5])
    table = paper_metrics("squeeze_target_balls", result)
    assert table["#Steps"]["mean"] == 4.0
    assert table["#Good"]["mean"] == 4 / 3 and table["#Bad"]["mean"] == 2 / 3
    assert table["G/B"]["mean"] == 2.0 and table["Reward"]["mean"] == 2.0
    assert set(paper_metrics("pendulum", result)) == {"Reward", "Length"}
