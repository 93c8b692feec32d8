"""What the ball tasks share: observation layouts, qualities and heuristics named by the task
classes, the bad-ball draw, and the squeeze scene spec (no simulation: nothing here steps a solver)."""

from types import SimpleNamespace

import numpy as np
import pytest

from fsc_torchrl.envs import ENVS, env_config, make_task
from fsc_torchrl.envs.ball_tasks import (QUALITIES, ObservationBlock, ObservationLayout, check_n_bad,
                                         draw_bad_balls)
from fsc_torchrl.envs.heuristics import HEURISTICS, make_heuristic
from fsc_torchrl.envs.registry import TASK_FAMILIES
from fsc_torchrl.features import pretrained
from fsc_torchrl.sim.scenes import SqueezeScene


def test_layout_width_and_vector_come_from_the_same_blocks():
    layout = ObservationLayout([ObservationBlock("a", 2), ObservationBlock("b", 1)])
    assert layout.dim == 3 and layout.names == ("a", "b") and layout.slice("b") == slice(2, 3)
    obs = layout.assemble({"b": np.array([[9.0]]), "a": np.array([[1, 2]], dtype=np.float64)})
    assert obs.dtype == np.float32 and obs.tolist() == [[1.0, 2.0, 9.0]]  # declared order, not the dict's
    with pytest.raises(ValueError, match=r"block 'a' has shape \(1, 3\), expected \[B, 2\]"):
        layout.assemble({"a": np.zeros((1, 3)), "b": np.zeros((1, 1))})
    with pytest.raises(ValueError, match="do not match the blocks"):
        layout.assemble({"a": np.zeros((1, 2))})
    with pytest.raises(ValueError, match="repeat"):
        ObservationLayout([ObservationBlock("a", 1), ObservationBlock("a", 1)])
    with pytest.raises(KeyError, match="no observation block 'c'"):
        layout.slice("c")


BALL_TASK_ENVS = [name for name in ENVS if env_config(name)["task"] in ("scoop", "squeeze")]


@pytest.mark.parametrize("name", BALL_TASK_ENVS)
def test_every_ball_task_names_its_qualities_heuristic_and_observation(name):
    task = make_task(name)
    assert dict(type(task).QUALITIES) == QUALITIES
    assert task.heuristic_name in HEURISTICS
    assert task.observation_dim == sum(b.width for b in task.observation_layout.blocks)
    assert ("bad_balls" in task.observation_layout.names) == ("target" in name)


def test_scoop_target_balls_names_its_own_heuristic():
    assert make_task("scoop_target_balls").heuristic_name == "scoop_target"
    assert make_task("scoop_balls").heuristic_name == "scoop"


def test_pretrained_qualities_read_the_task_classes():
    expected = set().union(*(set(task_cls.QUALITIES) for _, task_cls in TASK_FAMILIES.values()))
    assert pretrained.qualities() == tuple(sorted(expected)) == ("paper", "small")


def test_make_heuristic_lists_the_heuristics_for_a_task_without_one():
    class Unscripted:  # a FluidTask's default
        heuristic_name = None

    with pytest.raises(ValueError, match=r"no heuristic for task Unscripted \(heuristic_name=None\); have: \['balance', 'music', 'scoop', 'scoop_target', 'squeeze', 'transport'\]"):
        make_heuristic(SimpleNamespace(task=Unscripted()))


def test_bad_balls_drawn_per_env_and_returned_as_a_copy():
    task = make_task("squeeze_target_balls")
    assert task.bad_balls is None  # before the first reset
    rngs = [np.random.default_rng(s) for s in range(3)]
    task.on_reset(SimpleNamespace(num_envs=3), np.arange(3), rngs)
    bad = task.bad_balls
    assert bad.shape == (3, 5) and (bad.sum(1) == 2).all()
    expected = [draw_bad_balls(np.random.default_rng(s), 5, 2) for s in range(3)]
    np.testing.assert_array_equal(bad, expected)
    bad[:] = False
    assert (task.bad_balls.sum(1) == 2).all()
    assert make_task("squeeze_double_walls").bad_balls is None  # no target variant
    with pytest.raises(ValueError, match="n_bad must be an integer in 1..4, got 5"):
        check_n_bad(5, 5)


def test_squeeze_scene_floor_is_the_same_at_every_quality_and_bad_geometry_is_named():
    for quality in (1.0, 2.0):
        scene = SqueezeScene(quality=quality)
        assert scene.domain.interior_lo == (scene.floor, scene.floor) == (3 / 64, 3 / 64)
    assert SqueezeScene(left_wall_limits=[0.06, 0.3]).left_wall_limits == (0.06, 0.3)  # YAML lists become pairs
    with pytest.raises(ValueError, match="net_width"):
        SqueezeScene(net_width=0.03)
    with pytest.raises(ValueError, match="no room for 40 balls"):
        SqueezeScene(n_balls=40)
