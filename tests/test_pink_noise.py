"""PinkNoiseModule: spectrum, variance, per-env episode restarts, exploration modes, seeding, bounds."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential

from torchrl.data import Bounded
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from fsc_torchrl.modules import PinkNoiseModule, powerlaw_noise
from countdown_env import CountdownEnv

WIDE = 1e6  # action bounds that never clip, to look at the raw noise
SLOPE_TOLERANCE = 0.2


def run_noise(module, num_envs, action_dim, steps, restart_at=None):
    """Noise sequence ``[steps, num_envs, action_dim]`` (actions of zero in, is_init at step 0)."""
    td = TensorDict({"action": torch.zeros(num_envs, action_dim),
                     "is_init": torch.ones(num_envs, 1, dtype=torch.bool)}, [num_envs])
    out = []
    for t in range(steps):
        if t > 0:
            td["is_init"] = torch.zeros(num_envs, 1, dtype=torch.bool)
            if restart_at is not None and t == restart_at[0]:
                td["is_init"][restart_at[1]] = True
        td["action"] = torch.zeros(num_envs, action_dim)
        td = module(td)
        out.append(td["action"].clone())
    return torch.stack(out), td


def wide_spec(num_envs, action_dim):
    return Bounded(-WIDE, WIDE, (num_envs, action_dim))


def fitted_slope(x):
    """Slope of log PSD vs log f (f > 0), PSD averaged over all sequences; x: [T, ...]."""
    x = x.reshape(x.shape[0], -1).T.double()
    psd = (torch.fft.rfft(x, dim=-1).abs() ** 2).mean(0)
    freqs = torch.fft.rfftfreq(x.shape[-1], dtype=torch.float64)
    return np.polyfit(np.log(freqs[1:].numpy()), np.log(psd[1:].numpy()), 1)[0]


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_power_spectrum_slope_is_minus_beta(beta):
    envs, dims, length = 32, 2, 512
    module = PinkNoiseModule(wide_spec(envs, dims), sigma=1.0, beta=beta, seq_len=length, seed=0)
    noise, _ = run_noise(module, envs, dims, length)
    assert abs(fitted_slope(noise) + beta) < SLOPE_TOLERANCE


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_unit_variance_per_dimension_scaled_by_sigma(beta):
    envs, dims, length, sigma = 1024, 3, 256, 0.3
    module = PinkNoiseModule(wide_spec(envs, dims), sigma=sigma, beta=beta, seq_len=length, seed=1)
    noise, _ = run_noise(module, envs, dims, length)
    # variance over each episode's sequence, averaged over envs, per action dimension
    per_dim = (noise / sigma).var(dim=0, unbiased=False).mean(0)
    assert per_dim.shape == (dims,)
    torch.testing.assert_close(per_dim, torch.ones(dims), atol=0.1, rtol=0)


def test_envs_and_dimensions_are_independent():
    envs, dims, length = 16, 2, 512
    module = PinkNoiseModule(wide_spec(envs, dims), sigma=1.0, beta=1.0, seq_len=length, seed=2)
    noise, _ = run_noise(module, envs, dims, length)
    series = noise.reshape(length, -1).T  # one row per (env, dim)
    corr = torch.corrcoef(series)
    off_diag = corr[~torch.eye(corr.shape[0], dtype=torch.bool)]
    assert off_diag.abs().mean() < 0.2
    # within a sequence, pink noise is correlated in time (white noise would give ~0)
    lag1 = torch.stack([torch.corrcoef(torch.stack([s[:-1], s[1:]]))[0, 1] for s in series])
    assert lag1.mean() > 0.3


def test_is_init_restarts_only_that_envs_sequence():
    envs, dims, length = 3, 2, 50
    a = PinkNoiseModule(wide_spec(envs, dims), sigma=1.0, seq_len=length, seed=3)
    b = PinkNoiseModule(wide_spec(envs, dims), sigma=1.0, seq_len=length, seed=3)
    plain, _ = run_noise(a, envs, dims, 10)
    restarted, td = run_noise(b, envs, dims, 10, restart_at=(5, 1))
    # env 1 restarts at step 5: steps counted from there; envs 0 and 2 continue untouched
    assert td["_pink_steps"].tolist() == [10, 5, 10]
    torch.testing.assert_close(restarted[:, [0, 2]], plain[:, [0, 2]])
    torch.testing.assert_close(restarted[:5, 1], plain[:5, 1])
    assert not torch.allclose(restarted[5:, 1], plain[5:, 1])
    # the new sequence is used from its first element
    torch.testing.assert_close(restarted[5:, 1], td["_pink_sequence"][1, :, :5].T)


def test_sequence_follows_episodes_in_an_env_rollout():
    env = TransformedEnv(CountdownEnv(3, action_dim=2), InitTracker())
    zero_actor = TensorDictModule(lambda obs: torch.zeros(*obs.shape[:-1], 2), in_keys=["observation"], out_keys=["action"])
    noise = PinkNoiseModule(env.action_spec, sigma=0.1, seq_len=10, seed=4)
    data = env.rollout(12, TensorDictSequential(zero_actor, noise), break_when_any_done=False)
    episode_step = data["observation"][..., 0].long()  # the env counts steps since its reset
    torch.testing.assert_close(data["_pink_steps"], episode_step + 1)
    # each new episode of an env draws a new sequence
    env0 = data[0]
    starts = env0["is_init"][:, 0].nonzero()[:, 0].tolist()
    assert len(starts) >= 3
    seqs = [env0["_pink_sequence"][t] for t in starts]
    assert not torch.allclose(seqs[0], seqs[1]) and not torch.allclose(seqs[1], seqs[2])


def test_new_sequence_after_seq_len_steps():
    module = PinkNoiseModule(wide_spec(2, 1), sigma=1.0, seq_len=4, seed=5)
    noise, td = run_noise(module, 2, 1, 6)
    assert td["_pink_steps"].tolist() == [2, 2]
    assert not torch.allclose(noise[4:], noise[:2])


@pytest.mark.parametrize("mode", [ExplorationType.DETERMINISTIC, ExplorationType.MEAN, ExplorationType.MODE])
def test_no_noise_outside_random_exploration(mode):
    module = PinkNoiseModule(Bounded(-1.0, 1.0, (4, 2)), sigma=0.5, seq_len=20, seed=6)
    action = torch.rand(4, 2) * 2 - 1
    td = TensorDict({"action": action.clone(), "is_init": torch.ones(4, 1, dtype=torch.bool)}, [4])
    with set_exploration_type(mode):
        out = module(td)
    torch.testing.assert_close(out["action"], action)
    assert "_pink_steps" not in out.keys()
    with set_exploration_type(ExplorationType.RANDOM):
        assert not torch.allclose(module(td)["action"], action)


def test_seeded_reproducibility():
    make = lambda seed: PinkNoiseModule(wide_spec(3, 2), sigma=1.0, seq_len=16, seed=seed)
    first, _ = run_noise(make(7), 3, 2, 20, restart_at=(8, 0))
    again, _ = run_noise(make(7), 3, 2, 20, restart_at=(8, 0))
    other, _ = run_noise(make(8), 3, 2, 20, restart_at=(8, 0))
    torch.testing.assert_close(first, again)
    assert not torch.allclose(first, other)


def test_output_within_action_spec_bounds():
    low, high = torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 2.0])
    spec = Bounded(low.expand(8, 2), high.expand(8, 2), (8, 2))
    module = PinkNoiseModule(spec, sigma=5.0, seq_len=30, seed=9)
    td = TensorDict({"action": (low + high).expand(8, 2) / 2, "is_init": torch.ones(8, 1, dtype=torch.bool)}, [8])
    hit_bound = False
    for _ in range(30):
        td["action"] = ((low + high) / 2).expand(8, 2).clone()
        td = module(td)
        a = td["action"]
        assert (a >= low).all() and (a <= high).all()
        hit_bound |= bool(((a == low) | (a == high)).any())
    assert hit_bound  # sigma is large: the projection was exercised


def test_missing_is_init_warns_but_still_explores():
    module = PinkNoiseModule(wide_spec(2, 1), sigma=1.0, seq_len=8, seed=10)
    with pytest.warns(UserWarning, match="InitTracker"):
        out = module(TensorDict({"action": torch.zeros(2, 1)}, [2]))
    assert (out["action"] != 0).all() and out["_pink_steps"].tolist() == [1, 1]


def test_powerlaw_noise_shape_and_bad_arguments():
    x = powerlaw_noise(1.0, (3, 4, 64), generator=torch.Generator().manual_seed(0))
    assert x.shape == (3, 4, 64) and x.dtype == torch.get_default_dtype()
    with pytest.raises(ValueError, match="sigma"):
        PinkNoiseModule(wide_spec(1, 1), sigma=-0.1)
    with pytest.raises(ValueError, match="seq_len"):
        PinkNoiseModule(wide_spec(1, 1), seq_len=1)
    with pytest.raises(ValueError, match="beta"):
        PinkNoiseModule(wide_spec(1, 1), beta=float("nan"))
    with pytest.raises(ValueError, match="spec"):
        PinkNoiseModule(None)
