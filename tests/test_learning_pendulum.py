"""Learning check: TwoStepSD3, written as TorchRL components, on Pendulum-v1 with a short budget (slow).

Budget and networks are small to stay under a minute on 2 CPU cores: 4000 frames (1000 random
warm-up), one update per frame, 64x64 ReLU MLPs, batch 128, lr 1e-3, K = 10 target samples
(the paper's K = 50 costs ~5x more here), β = 10, pink-noise exploration σ = 0.1·max_action.
Measured on this machine (seed 0, 4000 frames, mean of 5 deterministic episodes): random -1002,
TD3 -953, SD3 -347, TwoStepSD3 -378 (TwoStepSD3 with seeds 1 and 2: -179, -195). Only
TwoStepSD3 is trained here: SD3's learning is asserted by test_sd3_dropin.py and
test_training_slow.py, and TD3 is TorchRL's own.
"""

import pytest
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn

from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, GymEnv, InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, RandomPolicy, ValueOperator
from torchrl.objectives import SoftUpdate

from fsc_torchrl.data import NStepTransitionBuilder
from fsc_torchrl.modules import PinkNoiseModule
from fsc_torchrl.objectives import TwinActorPolicy, TwoStepSD3Loss

SEED = 0
FRAMES = 4000
RANDOM_FRAMES = 1000
FRAMES_PER_BATCH = 200
EPISODE_LEN = 200
EVAL_EPISODES = 5
HIDDEN = 64
BATCH = 128
LR = 1e-3
GAMMA = 0.99
TAU = 0.005
NUM_SAMPLES = 10
BETA = 10.0
# thresholds chosen with margin below the measured returns; random is about -1200..-1500
TWO_STEP_MIN_RETURN = -800.0
MIN_GAIN_OVER_RANDOM = 400.0


def make_env(seed):
    env = TransformedEnv(GymEnv("Pendulum-v1"), Compose(InitTracker()))
    env.set_seed(seed)
    return env


def evaluate(policy, seed):
    env = make_env(seed)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        returns = [env.rollout(EPISODE_LEN, policy)["next", "reward"].sum().item() for _ in range(EVAL_EPISODES)]
    env.close()
    return sum(returns) / len(returns)


def train_two_step_sd3(seed=SEED):
    torch.manual_seed(seed)
    env = make_env(seed)
    spec = env.action_spec_unbatched
    max_action = float(spec.space.high.max())

    class ScaledTanh(nn.Module):
        def forward(self, x):
            return torch.tanh(x) * max_action

    actor = TensorDictModule(nn.Sequential(MLP(3, 1, num_cells=[HIDDEN, HIDDEN], activation_class=nn.ReLU), ScaledTanh()),
                             in_keys=["observation"], out_keys=["action"])
    critic = ValueOperator(MLP(4, 1, num_cells=[HIDDEN, HIDDEN], activation_class=nn.ReLU), in_keys=["observation", "action"])
    loss = TwoStepSD3Loss(actor, critic, action_spec=spec, num_samples=NUM_SAMPLES, beta=BETA)
    acting = TwinActorPolicy(loss)
    loss.make_value_estimator(gamma=GAMMA)
    target_updater = SoftUpdate(loss, tau=TAU)
    noise = PinkNoiseModule(spec, sigma=0.1 * max_action, beta=1.0, seq_len=EPISODE_LEN, seed=seed)
    collector = Collector(env, TensorDictSequential(acting, noise), frames_per_batch=FRAMES_PER_BATCH,
                          total_frames=FRAMES, init_random_frames=RANDOM_FRAMES, auto_register_policy_transforms=False)
    builder = NStepTransitionBuilder(2)
    replay = ReplayBuffer(storage=LazyTensorStorage(FRAMES), batch_size=BATCH)
    actor_opt = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=LR)
    critic_opt = torch.optim.Adam(loss.qvalue_network_params.values(True, True), lr=LR)
    collected = 0
    for data in collector:
        rows = builder(data)
        if rows.numel():
            replay.extend(rows)
        collected += data.numel()
        if collected < RANDOM_FRAMES:
            continue
        for _ in range(data.numel()):
            batch = replay.sample()
            value_loss, _ = loss.value_loss(batch)
            critic_opt.zero_grad()
            value_loss.backward()
            critic_opt.step()
            # SD3 updates actors and targets every step (Pan et al.), no TD3-style delay
            actor_loss, _ = loss.actor_loss(batch)
            actor_opt.zero_grad()
            actor_loss.backward()
            actor_opt.step()
            target_updater.step()
    collector.shutdown()
    return evaluate(acting, seed + 1000)


@pytest.fixture
def single_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the machine is shared: do not oversubscribe it
    yield
    torch.set_num_threads(threads)


@pytest.mark.slow
def test_two_step_sd3_learns_pendulum(single_thread):
    torch.manual_seed(SEED)  # RandomPolicy draws from torch's global RNG
    random_return = evaluate(RandomPolicy(make_env(SEED).action_spec), SEED + 1000)
    learned = train_two_step_sd3()
    print(f"\nPendulum-v1 after {FRAMES} frames: random {random_return:.0f}, TwoStepSD3 {learned:.0f}")
    assert learned > TWO_STEP_MIN_RETURN, learned
    assert learned > random_return + MIN_GAIN_OVER_RANDOM, (random_return, learned)
