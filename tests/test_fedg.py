"""FEDG: guide selection during collection, routing to D / D_Omega, mixed sampling, baselines."""

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from torchrl.collectors import Collector
from torchrl.data import Bounded, Categorical, Composite, LazyTensorStorage, ReplayBuffer, Unbounded
from torchrl.envs import EnvBase, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import SoftUpdate

from fsc_torchrl.data import CurriculumReward, FEDGRouter, MixedReplaySampler, NStepTransitionBuilder, RewardMerge
from fsc_torchrl.modules import AppendGuideBit, FEDGGuideSelector
from fsc_torchrl.objectives import TwoStepSD3Loss

GUIDE_PROB = 0.3
SUBGOAL_X = 0.5  # Omega = {x > 0.5}
GUIDE_ACTION, TASK_ACTION = 1.0, -0.5
BINOMIAL_SIGMAS = 4.0


class SubgoalLineEnv(EnvBase):
    """Points on a line, ``x' = x + 0.1 a``; the sub-goal region is ``x > 0.5``
    (``subgoal_reward = 1`` there); episodes start at ``x ~ U(0, 1)``; each step has a unique id."""

    def __init__(self, num_envs=4, seed=0):
        super().__init__(batch_size=torch.Size([num_envs]))
        b = self.batch_size
        col = lambda: Unbounded(shape=(*b, 1))
        self.observation_spec = Composite(observation=col(), subgoal_reward=col(), step_id=col(), shape=b)
        self.action_spec = Bounded(-1.0, 1.0, shape=(*b, 1))
        self.reward_spec = Unbounded(shape=(*b, 1))
        flag = lambda: Categorical(2, shape=(*b, 1), dtype=torch.bool)
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=b)
        self._rng = torch.Generator().manual_seed(seed)
        self._x = torch.zeros(num_envs, 1)
        self._count = 0

    def _obs(self):
        ids = self._count * self.batch_size[0] + torch.arange(self.batch_size[0], dtype=torch.float32)[:, None]
        self._count += 1
        return {"observation": self._x.clone(), "subgoal_reward": (self._x > SUBGOAL_X).float(), "step_id": ids}

    def _reset(self, td, **kwargs):
        mask = td.get("_reset").reshape(-1, 1) if td is not None and "_reset" in td.keys() else torch.ones_like(self._x, dtype=torch.bool)
        self._x = torch.where(mask, torch.rand(self._x.shape, generator=self._rng), self._x)
        z = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        return TensorDict(**self._obs(), done=z, terminated=z.clone(), truncated=z.clone(), batch_size=self.batch_size)

    def _step(self, td):
        self._x = self._x + 0.1 * td["action"]
        term = self._x >= 1.0
        return TensorDict(**self._obs(), reward=-(self._x - 1).abs(), done=term, terminated=term.clone(),
                          truncated=torch.zeros_like(term), batch_size=self.batch_size)

    def _set_seed(self, seed):
        self._rng.manual_seed(seed)
        return seed


def bit_actor():
    """Acts GUIDE_ACTION with guide bit 1 and TASK_ACTION with bit 0 (reads the FEDG observation)."""
    head = TensorDictModule(lambda x: torch.where(x[..., -1:] > 0.5, GUIDE_ACTION, TASK_ACTION),
                            in_keys=["fedg_observation"], out_keys=["action"])
    return TensorDictSequential(AppendGuideBit(), head)


def collect(frames=4 * 600, seed=0, frames_per_batch=4 * 50):
    env = TransformedEnv(SubgoalLineEnv(4, seed=seed), StepCounter(max_steps=15))
    policy = FEDGGuideSelector(bit_actor(), GUIDE_PROB, seed=seed)
    collector = Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=frames,
                          auto_register_policy_transforms=False)
    batches = list(collector)
    collector.shutdown()
    return batches


@pytest.fixture(scope="module")
def batches():
    return collect()


def test_guide_acts_with_the_guiding_probability_only_outside_omega(batches):
    data = torch.cat([b.reshape(-1) for b in batches])
    outside = data["subgoal_reward"][:, 0] == 0
    active = data["guide_active"][:, 0]
    assert not active[~outside].any()  # r_Omega(s) != 0: always the task policy
    n = int(outside.sum())
    assert n > 500 and (~outside).sum() > 500  # both regions were visited
    rate = active[outside].float().mean().item()
    tolerance = BINOMIAL_SIGMAS * math.sqrt(GUIDE_PROB * (1 - GUIDE_PROB) / n)
    assert abs(rate - GUIDE_PROB) < tolerance, (rate, tolerance)
    # the actor saw the bit: guide action exactly where the guide was selected
    expected = torch.where(active, GUIDE_ACTION, TASK_ACTION)
    torch.testing.assert_close(data["action"][:, 0], expected)
    torch.testing.assert_close(data["guide_bit"][:, 0], active.float())


@pytest.mark.parametrize("guide_prob", [0.0, 1.0])
def test_guide_probability_extremes(guide_prob):
    td = TensorDict({"observation": torch.zeros(64, 1), "subgoal_reward": torch.zeros(64, 1)}, [64])
    td["subgoal_reward"][:8] = 1.0
    out = FEDGGuideSelector(bit_actor(), guide_prob, seed=0)(td)
    assert out["guide_active"][:8].sum() == 0
    assert (out["guide_active"][8:] == bool(guide_prob)).all()


def test_evaluation_uses_the_task_policy_only():
    td = TensorDict({"observation": torch.zeros(256, 1), "subgoal_reward": torch.zeros(256, 1)}, [256])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = FEDGGuideSelector(bit_actor(), 1.0, seed=0)(td)
    assert not out["guide_active"].any() and (out["action"] == TASK_ACTION).all()


def test_router_sends_exactly_the_r_omega_zero_transitions_to_d_omega(batches):
    builder = NStepTransitionBuilder(2)
    chunks = [builder(b) for b in batches] + [builder.flush()]
    rows = torch.cat([c for c in chunks if c is not None])
    task, guide = FEDGRouter().split(rows)
    all_ids = set(rows["step_id"][:, 0].tolist())
    expected_guide_ids = set(rows["step_id"][rows["subgoal_reward"][:, 0] == 0][:, 0].tolist())
    assert set(task["step_id"][:, 0].tolist()) == all_ids and task.numel() == rows.numel()
    assert set(guide["step_id"][:, 0].tolist()) == expected_guide_ids and guide.numel() == len(expected_guide_ids)
    assert 0 < guide.numel() < rows.numel()
    # D keeps the task reward, D_Omega gets r_Omega of the state reached, at every level
    torch.testing.assert_close(task["next", "reward"], rows["next", "reward"])
    torch.testing.assert_close(guide["next", "reward"], guide["next", "subgoal_reward"])
    torch.testing.assert_close(guide["next", "next", "reward"], guide["next", "next", "subgoal_reward"])
    for key in [("guide_bit",), ("next", "guide_bit"), ("next", "next", "guide_bit")]:
        assert (task[key] == 0).all() and (guide[key] == 1).all()
    # stored rows are not modified
    assert "guide_bit" not in rows["next"].keys()


def test_router_on_hand_built_rows_and_subgoal_termination():
    rows = TensorDict({
        "observation": torch.arange(4.0)[:, None],
        "subgoal_reward": torch.tensor([[0.0], [1.0], [0.0], [0.05]]),
        "next": {"observation": torch.arange(4.0)[:, None] + 1,
                 "reward": torch.full((4, 1), -1.0),
                 "subgoal_reward": torch.tensor([[1.0], [1.0], [0.0], [0.0]]),
                 "done": torch.zeros(4, 1, dtype=torch.bool),
                 "terminated": torch.zeros(4, 1, dtype=torch.bool)},
    }, [4])
    guide = FEDGRouter().guide_rows(rows)
    assert guide["observation"][:, 0].tolist() == [0.0, 2.0]
    assert guide["next", "reward"][:, 0].tolist() == [1.0, 0.0]
    assert not guide["next", "terminated"].any()
    ending = FEDGRouter(subgoal_terminates=True).guide_rows(rows)
    assert ending["next", "terminated"][:, 0].tolist() == [True, False]
    assert ending["next", "done"][:, 0].tolist() == [True, False]
    # a tolerance makes small sub-goal rewards count as "not reached"
    assert FEDGRouter(subgoal_atol=0.1).guide_rows(rows)["observation"][:, 0].tolist() == [0.0, 2.0, 3.0]


def test_buffers_and_mixed_sampler_ratio(batches):
    builder = NStepTransitionBuilder(2)
    task_rb = ReplayBuffer(storage=LazyTensorStorage(10_000))
    guide_rb = ReplayBuffer(storage=LazyTensorStorage(10_000))
    router = FEDGRouter()
    sampler = MixedReplaySampler(task_rb, guide_rb)
    with pytest.raises(ValueError, match="empty"):
        sampler.sample(8)
    counts = [router.extend(builder(b), task_rb, guide_rb) for b in batches]
    assert len(task_rb) == sum(c[0] for c in counts) and len(guide_rb) == sum(c[1] for c in counts) > 0
    batch = sampler.sample(64)
    assert batch.shape == (64,) and batch["guide_bit"].sum() == 32
    assert MixedReplaySampler(task_rb, guide_rb, ratio=(3, 1)).sample(64)["guide_bit"].sum() == 16
    only_task = MixedReplaySampler(task_rb, ReplayBuffer(storage=LazyTensorStorage(10)))
    assert only_task.split_batch(64) == (64, 0)
    with pytest.raises(ValueError, match="ratio"):
        MixedReplaySampler(task_rb, guide_rb, ratio=(0, 0))


def test_shared_networks_train_on_the_mixed_batch(batches):
    """The guide bit reaches actor and critic: one TwoStepSD3 update on a D + D_Omega batch."""
    builder = NStepTransitionBuilder(2)
    task, guide = FEDGRouter().split(torch.cat([builder(b) for b in batches]))
    batch = torch.cat([task[:32], guide[:32]])
    actor = TensorDictSequential(AppendGuideBit(), TensorDictModule(nn.Sequential(nn.Linear(2, 1), nn.Tanh()),
                                                                     in_keys=["fedg_observation"], out_keys=["action"]))
    critic = TensorDictSequential(AppendGuideBit(), ValueOperator(MLP(3, 1, num_cells=[8]), in_keys=["fedg_observation", "action"]))
    loss = TwoStepSD3Loss(actor, critic, bounds=(-1.0, 1.0), num_samples=4)
    SoftUpdate(loss, tau=0.005)
    assert "guide_bit" in loss.in_keys and ("next", "next", "guide_bit") in loss.in_keys
    out = loss(batch)
    (out["loss_actor"] + out["loss_qvalue"]).backward()
    assert all(p.grad is not None for p in loss.parameters())
    # the bit changes the value: the same states with the other bit give other targets
    flipped = batch.clone()
    for key in [("guide_bit",), ("next", "guide_bit"), ("next", "next", "guide_bit")]:
        flipped[key] = 1 - flipped[key]
    torch.manual_seed(0)
    a = loss.target_value(batch)
    torch.manual_seed(0)
    assert not torch.allclose(a, loss.target_value(flipped))


def test_append_guide_bit():
    td = TensorDict({"observation": torch.ones(3, 2), "guide_bit": torch.tensor([[0.0], [1.0], [1.0]])}, [3])
    out = AppendGuideBit(num_bits=2)(td)["fedg_observation"]
    assert out.tolist() == [[1, 1, 0, 0], [1, 1, 1, 1], [1, 1, 1, 1]]
    with pytest.raises(ValueError, match="guide_bit"):
        AppendGuideBit()(TensorDict({"observation": torch.ones(3, 2)}, [3]))
    with pytest.raises(ValueError, match="num_bits"):
        AppendGuideBit(num_bits=0)


def test_selector_bad_input():
    with pytest.raises(ValueError, match="guide_prob"):
        FEDGGuideSelector(bit_actor(), 1.5)
    with pytest.raises(ValueError, match="subgoal_reward"):
        FEDGGuideSelector(bit_actor())(TensorDict({"observation": torch.zeros(2, 1)}, [2]))


def make_two_level_rows():
    return TensorDict({
        "observation": torch.zeros(2, 1),
        "next": {"reward": torch.tensor([[1.0], [2.0]]), "subgoal_reward": torch.tensor([[0.0], [0.5]]),
                 "next": {"reward": torch.tensor([[3.0], [4.0]]), "subgoal_reward": torch.tensor([[1.0], [0.0]])}},
    }, [2])


def test_curriculum_uses_subgoal_reward_for_the_first_quarter():
    rows = make_two_level_rows()
    schedule = CurriculumReward(total_frames=1000)
    early = schedule(rows, frames=249)
    assert early["next", "reward"][:, 0].tolist() == [0.0, 0.5]
    assert early["next", "next", "reward"][:, 0].tolist() == [1.0, 0.0]
    late = schedule(rows, frames=250)
    assert late["next", "reward"][:, 0].tolist() == [1.0, 2.0]
    assert rows["next", "reward"][:, 0].tolist() == [1.0, 2.0]  # input untouched
    with pytest.raises(ValueError, match="switch_fraction"):
        CurriculumReward(1000, switch_fraction=1.5)


def test_reward_merge_sums_both_rewards():
    rows = make_two_level_rows()
    merged = RewardMerge()(rows)
    assert merged["next", "reward"][:, 0].tolist() == [1.0, 2.5]
    assert merged["next", "next", "reward"][:, 0].tolist() == [4.0, 4.0]
    assert RewardMerge(subgoal_weight=2.0)(rows)["next", "reward"][:, 0].tolist() == [1.0, 3.0]
