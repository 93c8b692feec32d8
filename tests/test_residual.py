"""Residual control (fsc_torchrl.envs.residual): the policy's action corrects the task's heuristic.

Checked exactly on scoop_target_balls: a zero residual replays the heuristic's own episode, a
saturating one replays the clipped action, the replay keeps the policy's action, and the
config refuses what cannot hold before anything is simulated.
"""

import re
from pathlib import Path

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from fsc_torchrl.envs import make_env
from fsc_torchrl.envs.heuristics import make_heuristic
from fsc_torchrl.envs.residual import ResidualAction
from fsc_torchrl.sim import init_taichi
from fsc_torchrl.training import compose_config, validate_config
from fsc_torchrl.training.environment import make_env as make_run_env

ROOT = Path(__file__).resolve().parents[1]
TASK = "scoop_target_balls"
STEPS = 12


@pytest.fixture(scope="module", autouse=True)
def _taichi():
    init_taichi("cpu", fast_compile=True)


def _episode(env, act):
    """Rewards ``[STEPS, B]`` and final observation of ``STEPS`` steps with ``act(td)`` -> action."""
    td = env.reset()
    rewards = []
    for _ in range(STEPS):
        td = env.step(td.set("action", act(td)))
        rewards.append(td["next", "reward"].reshape(-1).clone())
        td = td["next"]
    return torch.stack(rewards), td["observation"].clone()


def test_a_zero_residual_is_the_heuristic_and_a_saturated_one_is_the_clipped_action():
    base = make_env(TASK, num_envs=2, seed=3)  # one env: set_seed(3) before each episode gives the same starts
    heuristic = make_heuristic(base)
    expected = _episode(base, lambda td: torch.as_tensor(heuristic.actions()))
    base.set_seed(3)
    ones = _episode(base, lambda td: torch.ones(2, 3))
    base.set_seed(3)
    zero = _episode(TransformedEnv(base, ResidualAction(base, scale=0.3)), lambda td: torch.zeros(2, 3))
    assert torch.equal(zero[0], expected[0]) and torch.equal(zero[1], expected[1])
    # scale 2 and a residual of +1: h + 2 >= 1 everywhere, so the env receives the box's corner
    base.set_seed(3)
    corner = _episode(TransformedEnv(base, ResidualAction(base, scale=2.0)), lambda td: torch.ones(2, 3))
    base.close()
    assert torch.equal(corner[0], ones[0]) and torch.equal(corner[1], ones[1])
    assert not torch.equal(corner[1], zero[1])


def test_the_step_keeps_the_policys_action_and_refuses_a_non_finite_one():
    base = make_env(TASK, num_envs=2, seed=0)
    env = TransformedEnv(base, ResidualAction(base, scale=0.2))
    td = env.reset()
    action = torch.tensor([[0.5, -0.25, 1.0], [0.0, 0.1, -1.0]])
    out = env.step(td.set("action", action.clone()))
    assert torch.equal(out["action"], action)  # what the replay stores: the residual, not h + 0.2 a
    with pytest.raises(ValueError, match="nan|NaN|finite"):
        env.step(out["next"].set("action", torch.full((2, 3), float("nan"))))
    base.close()


def test_the_run_config_builds_the_residual_env():
    cfg = compose_config([f"env={TASK}", f"experiment=cpu/{TASK}", "residual.base=heuristic", "residual.scale=0.25",
                          "collector.num_envs=1"])
    validate_config(cfg)
    env = make_run_env(cfg, num_envs=1, seed=0)
    residuals = [t for t in env.transform if isinstance(t, ResidualAction)]
    assert len(residuals) == 1 and residuals[0].scale == 0.25
    check_env_specs(env)  # the transform leaves every spec as the task's
    env.close()
    plain = make_run_env(compose_config([f"env={TASK}", f"experiment=cpu/{TASK}"]), num_envs=1, seed=0)
    assert not any(isinstance(t, ResidualAction) for t in plain.transform)  # the default: no residual
    plain.close()


@pytest.mark.parametrize("overrides, message", [
    (["residual.base=expert"], "unknown residual.base='expert'; valid: ['none', 'heuristic']"),
    (["residual.base=heuristic", "residual.scale=0"], "residual.scale must be in (0, 2] (action units), got 0"),
    (["residual.base=heuristic", "residual.scale=3"], "residual.scale must be in (0, 2] (action units), got 3"),
    (["residual.base=heuristic", "residual.scale=big"], "got 'big'"),
    (["residual.base=heuristic", "collector.init_policy=heuristic"],
     "collector.init_policy=heuristic with residual.base=heuristic"),
    (["env=pendulum", "residual.base=heuristic"], "residual.base=heuristic: env 'pendulum' (gym Pendulum-v1) has no"),
])
def test_bad_residual_config_names_the_bad_value(overrides, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        validate_config(compose_config([f"env={TASK}", *overrides]))


def test_bad_scale_of_the_transform_itself():
    base = make_env(TASK, num_envs=1, seed=0)
    with pytest.raises(ValueError, match="residual.scale must be in"):
        ResidualAction(base, scale=-0.1)
    base.close()


def test_a_residual_run_trains_and_evaluates_as_a_residual_while_its_baselines_act_alone(tmp_path):
    """Through the trainer: the replay holds the policy's residuals (the warm-up's uniform ones),
    the trained policy is evaluated through the residual env, and policy=heuristic on the same
    checkpoint is the heuristic acting alone, episode for episode."""
    from omegaconf import OmegaConf

    from fsc_torchrl.training.policy_eval import evaluate
    from fsc_torchrl.training.trainer import Trainer

    run_dir = tmp_path / "run"
    cfg = compose_config([
        f"env={TASK}", f"experiment=cpu/{TASK}", "algo=td3", "residual.base=heuristic", "residual.scale=0.2",
        "collector.mode=sync", "collector.num_envs=2", "collector.frames_per_batch=20", "collector.init_random_frames=20",
        "collector.total_frames=40", "network.hidden=[16,16]", "optim.batch_size=8", "env.max_steps=20",
        "eval.episodes=1", "eval.num_envs=1", "eval.every_frames=100000", "checkpoint.every_frames=100000",
        "progress_bar=false", "plot=false", "fast_compile=true", f"run_dir={run_dir}"])
    trainer = Trainer(cfg)
    trainer.run()
    warm_up = trainer.buffers["task"][:20]["action"]
    assert warm_up.abs().max() < 1.0 and warm_up.std() > 0.4  # U[-1, 1] residuals, not h + 0.2 a
    evaluate_cfg = OmegaConf.load(ROOT / "conf" / "evaluate.yaml")
    for key in ("defaults", "hydra"):
        evaluate_cfg.pop(key)
    common = dict(episodes=2, num_envs=2, video=False, fast_compile=True)
    trained = evaluate(OmegaConf.merge(evaluate_cfg, dict(checkpoint=str(run_dir), out_dir=str(tmp_path / "t"), **common)))
    assert "residual x0.2 of the heuristic" in trained["label"]
    on_run = evaluate(OmegaConf.merge(evaluate_cfg, dict(checkpoint=str(run_dir), policy="heuristic",
                                                         env={"max_steps": 20}, out_dir=str(tmp_path / "h"), **common)))
    alone = evaluate(OmegaConf.merge(evaluate_cfg, dict(env_name=TASK, policy="heuristic", env={"max_steps": 20},
                                                        out_dir=str(tmp_path / "a"), **common)))
    assert on_run["per_episode"] == alone["per_episode"]
