"""SD3Loss drops into a TorchRL user's TD3 script: the actor the user collects with is trained.

The script below is TorchRL's sota TD3 recipe in miniature (its own actor in the collector,
``SoftUpdate``, ``Collector``, ``ReplayBuffer``, Adam over ``loss.actor_network_params``) with
``TD3Loss`` swapped for ``SD3Loss`` and ``AdditiveGaussianModule`` for ``PinkNoiseModule``,
nothing else changed. Before the twin actors shared storage with the module passed, the same
script ended at -1106 after 10 200 updates (its actor was never trained).
"""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import GymEnv, InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, TanhModule, ValueOperator
from torchrl.objectives import SoftUpdate

from fsc_torchrl.modules import PinkNoiseModule
from fsc_torchrl.objectives import SD3Loss

SEED = 0
FRAMES, RANDOM_FRAMES, FRAMES_PER_BATCH = 4000, 1000, 200
EPISODE_LEN = 200
MIN_RETURN = -600.0  # a random policy gets about -1200


def make_env(seed):
    env = TransformedEnv(GymEnv("Pendulum-v1"), InitTracker())
    env.set_seed(seed)
    return env


def make_actor(action_spec, obs_dim=3, hidden=64):
    return TensorDictSequential(
        TensorDictModule(MLP(in_features=obs_dim, out_features=action_spec.shape[-1], num_cells=[hidden, hidden],
                             activation_class=nn.ReLU), in_keys=["observation"], out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec),
    )


def make_qvalue(obs_dim=3, action_dim=1, hidden=64):
    return ValueOperator(MLP(in_features=obs_dim + action_dim, out_features=1, num_cells=[hidden, hidden],
                             activation_class=nn.ReLU), in_keys=["observation", "action"])


def user_td3_script_with_sd3(seed=SEED):
    """A TorchRL user's TD3 training loop with SD3Loss; returns the actor the user built."""
    torch.manual_seed(seed)
    env = make_env(seed)
    action_spec = env.action_spec_unbatched
    actor = make_actor(action_spec)
    qvalue = make_qvalue()
    exploration_policy = TensorDictSequential(actor, PinkNoiseModule(action_spec, sigma=0.1, seq_len=EPISODE_LEN, seed=seed))
    loss = SD3Loss(actor, qvalue, action_spec=action_spec, num_samples=10)
    loss.make_value_estimator(gamma=0.99)
    target_net_updater = SoftUpdate(loss, tau=0.005)
    collector = Collector(env, exploration_policy, frames_per_batch=FRAMES_PER_BATCH, total_frames=FRAMES,
                          init_random_frames=RANDOM_FRAMES, auto_register_policy_transforms=False)
    replay_buffer = ReplayBuffer(storage=LazyTensorStorage(FRAMES), batch_size=128)
    optimizer_actor = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=1e-3)
    optimizer_critic = torch.optim.Adam(loss.qvalue_network_params.values(True, True), lr=1e-3)
    collected = 0
    for data in collector:
        replay_buffer.extend(data.reshape(-1))
        collected += data.numel()
        if collected < RANDOM_FRAMES:
            continue
        for _ in range(data.numel()):
            sampled = replay_buffer.sample()
            q_loss, _ = loss.value_loss(sampled)
            optimizer_critic.zero_grad()
            q_loss.backward()
            optimizer_critic.step()
            actor_loss, _ = loss.actor_loss(sampled)
            optimizer_actor.zero_grad()
            actor_loss.backward()
            optimizer_actor.step()
            target_net_updater.step()
    collector.shutdown()
    return actor


def deterministic_return(policy, seed, episodes=5):
    env = make_env(seed)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        returns = [env.rollout(EPISODE_LEN, policy)["next", "reward"].sum().item() for _ in range(episodes)]
    env.close()
    return sum(returns) / len(returns)


@pytest.fixture
def single_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_one_optimiser_step_on_the_loss_changes_the_users_actor(single_thread):
    env = make_env(SEED)
    spec = env.action_spec_unbatched
    torch.manual_seed(0)
    actor = make_actor(spec)
    states = TensorDict({"observation": torch.randn(64, 3)}, [64])
    before = actor(states.clone())["action"]
    loss = SD3Loss(actor, make_qvalue(), action_spec=spec, num_samples=4)
    loss.make_value_estimator(gamma=0.99)
    SoftUpdate(loss, tau=0.005)
    # twin 0 is the module passed: same weights, same actions
    torch.testing.assert_close(actor(states.clone())["action"], before)
    torch.testing.assert_close(loss._actions_and_own_q(states, detach_critic=True)[0][0], before)
    optimizer = torch.optim.Adam(loss.actor_network_params.values(True, True), lr=1e-2)
    actor_loss, _ = loss.actor_loss(states)
    actor_loss.backward()
    optimizer.step()
    after = actor(states.clone())["action"]
    assert not torch.allclose(after, before)
    with torch.no_grad():
        torch.testing.assert_close(after, loss._actions_and_own_q(states, detach_critic=True)[0][0])
    assert list(actor.parameters())  # the user's module keeps its parameters (views of twin 0)


def test_a_list_of_two_actors_shares_both():
    spec = make_env(SEED).action_spec_unbatched
    actors = [make_actor(spec), make_actor(spec)]
    loss = SD3Loss(actors, make_qvalue(), action_spec=spec)
    stacked = loss.actor_network_params["module", "0", "module", "0", "weight"]
    for i, actor in enumerate(actors):
        assert actor.module[0].module[0].weight.data_ptr() == stacked[i].data_ptr()


@pytest.mark.slow
def test_a_torchrl_td3_script_with_sd3loss_learns_pendulum(single_thread):
    actor = user_td3_script_with_sd3()
    final = deterministic_return(actor, SEED + 1000)
    print(f"\nPendulum-v1, the user's own actor after {FRAMES} frames: {final:.0f}")
    assert final > MIN_RETURN
