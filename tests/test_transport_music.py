"""The 3D transport (paper 5.4) and music (5.5) tasks: targets, Omega, notes, hits and scripts on
hand-built states; the keyboard stopping a ball in the simulator; bad input."""

from types import SimpleNamespace

import numpy as np
import pytest

from fsc_torchrl.envs import make_env, make_task
from fsc_torchrl.envs.heuristics import MusicHeuristic, TransportHeuristic, make_heuristic
from fsc_torchrl.envs.music import MusicConfig
from fsc_torchrl.envs.music_scripts import SHIPPED_SCRIPTS, load_script, parse_script, random_script
from fsc_torchrl.envs.transport import TransportConfig


class FakeSolver(SimpleNamespace):
    """What a task reads of the solver: ``num_envs`` and ``body_state()`` of live arrays."""

    def __init__(self, positions, velocities=None):
        p = np.asarray(positions, dtype=np.float32)
        v = np.zeros_like(p) if velocities is None else np.asarray(velocities, dtype=np.float32)
        super().__init__(num_envs=p.shape[0], p=p, v=v)

    def body_state(self):
        return {"position": self.p, "velocity": self.v}


def _reset(task, solver, seed=0):
    rngs = [np.random.default_rng(seed + i) for i in range(solver.num_envs)]
    task.on_reset(solver, np.arange(solver.num_envs), rngs)
    return task


# -- transport --------------------------------------------------------------------------------------
def test_transport_x_reward_omega_and_a_reached_target_is_replaced():
    task = make_task("transport_x")
    cfg = task.config
    solver = FakeSolver([[(0.70, 0.50, 0.30)], [(0.93, 0.55, 0.32)]], [[(0.5, 0.0, 0.0)], [(0.0, 0.0, 0.0)]])
    _reset(task, solver)
    target = task.targets
    assert np.all(np.abs(target[:, 0] - cfg.spawn[0][0]) >= cfg.min_target_shift - 1e-12)
    assert np.all((target[:, 0] >= 0.65) & (target[:, 0] <= 1.05))
    np.testing.assert_allclose(target[:, 1:], [[0.55, 0.32]] * 2)
    # put the targets where we want them: env 0 far (x miss), env 1 reached
    task._target[:] = [(1.0, 0.55, 0.32), (0.91, 0.55, 0.32)]
    out = task.evaluate(solver, np.array([1, 1]))
    p = solver.p[:, 0].astype(np.float64)
    for b, t in enumerate([(1.0, 0.55, 0.32), (0.91, 0.55, 0.32)]):
        d2 = np.sum((np.asarray(t) - p[b]) ** 2)
        miss = abs(t[0] - p[b, 0]) > cfg.block_size[0]
        expected = 0.25 * np.exp(-30 * d2) + 0.15 * np.exp(-np.sum(solver.v[b, 0].astype(np.float64) ** 2)) - 0.1 * miss
        assert out.reward[b] == pytest.approx(expected, rel=1e-6), b
    # Omega (paper): |x - (floor(x*/d) + 1/2) d| < d / 2: env 0's block is [1.0, 1.1) (x 0.70 out),
    # env 1's is [0.9, 1.0) (x 0.93 in)
    assert out.metrics["in_subgoal"].tolist() == [False, True]
    np.testing.assert_allclose(out.subgoal_reward, [0.0, cfg.subgoal_reward])
    # env 1 reached its target (|0.93 - 0.91| < 0.04): counted, replaced at least 0.15 m away, observed
    assert out.metrics["targets_reached"].tolist() == [0, 1]
    assert abs(task.targets[1, 0] - 0.91) >= cfg.min_target_shift
    np.testing.assert_allclose(out.observation[1, 6:9], task.targets[1], rtol=1e-6)
    np.testing.assert_allclose(out.observation[:, 9], [1.0 - 1 / 250, 1.0], rtol=1e-6)  # time_left
    assert not out.terminated.any()
    # evaluated again at the same step (a partial reset of another env): nothing is counted twice
    again = task.evaluate(solver, np.array([1, 1]))
    assert again.metrics["targets_reached"].tolist() == [0, 1]


def test_transport_x_a_missed_target_terminates_and_3d_redraws_it():
    for name, terminates in (("transport_x", True), ("transport_3d", False)):
        task = make_task(name)
        solver = FakeSolver([[(0.85, 0.55, 0.32)]])
        _reset(task, solver)
        task._target[:] = (0.6, 0.45, 0.26) if not terminates else (0.65, 0.55, 0.32)  # far from the ball
        before = task.targets.copy()
        out = task.evaluate(solver, np.array([249]))
        assert not out.terminated[0]
        out = task.evaluate(solver, np.array([250]))  # reach_steps = 250 without reaching it
        assert bool(out.terminated[0]) == terminates and bool(out.metrics["timed_out"][0]) == terminates
        assert np.array_equal(task.targets, before) == terminates, name


def test_transport_3d_targets_are_the_cell_centres_and_omega_is_the_cells_xz_extent():
    task = make_task("transport_3d")
    assert task.cell_centers.shape == (12, 3)  # 3 x 2 x 2
    for axis, centres in enumerate(([0.6 + 0.5 / 6, 0.85, 1.1 - 0.5 / 6], [0.49, 0.67], [0.26, 0.38])):
        np.testing.assert_allclose(np.unique(np.round(task.cell_centers[:, axis], 9)), centres, rtol=1e-8)
    solver = FakeSolver([[(0.70, 0.70, 0.25)], [(0.70, 0.45, 0.33)], [(0.80, 0.45, 0.25)]])
    _reset(task, solver)
    cell = task.cell_centers[0]  # x [0.6, 0.767), z [0.2, 0.32)
    task._target[:] = cell
    out = task.evaluate(solver, np.array([1, 1, 1]))
    # env 0: in x and z (any height); env 1: z 0.33 outside; env 2: x 0.80 outside
    assert out.metrics["in_subgoal"].tolist() == [True, False, False]
    p = solver.p[:, 0].astype(np.float64)
    expected = 0.25 * np.exp(-30 * np.sum((cell - p) ** 2, axis=1)) + 0.15  # Eq. 7: no x-miss term
    np.testing.assert_allclose(out.reward, expected, rtol=1e-6)
    # redraws never repeat the current cell
    rng = np.random.default_rng(0)
    task._rngs[0] = rng
    for _ in range(50):
        previous = int(task._cell[0])
        task._draw(0, previous_x=0.0, previous_cell=previous)
        assert task._cell[0] != previous


@pytest.mark.parametrize("options, message", [
    (dict(variant="y"), "unknown transport variant 'y'; valid: \\['x', '3d'\\]"),
    (dict(on_timeout="wait"), "unknown on_timeout 'wait'"),
    (dict(n_bodies=2), "transport carries one ball"),
    (dict(min_target_shift=0.3), "min_target_shift must be in"),
    (dict(cells=(1, 1, 1)), "cells must be 3 positive integers"),
    (dict(reach_steps=0), "reach_steps must be a positive integer"),
    (dict(target_x_range=(1.0, 0.5)), "target_x_range must be \\(lo, hi\\)"),
    (dict(spout_starts=((1.5, 0.08, 0.32),)), "spout_starts .* lie outside spout_x_range"),
])
def test_transport_bad_config_names_the_value(options, message):
    with pytest.raises(ValueError, match=message):
        TransportConfig(**options)


# -- music: scripts -----------------------------------------------------------------------------------
def test_scripts_parse_names_and_indices_and_seconds_become_steps():
    script = parse_script("# a comment\n0.8 C\n\n1.2 e   # trailing comment\n1.0 6 1\n", n_balls=2,
                          control_dt=0.004, max_steps=1500)
    assert script.times[0].tolist() == [200, 300] and script.keys[0].tolist() == [0, 2]
    assert script.times[1].tolist() == [250] and script.keys[1].tolist() == [6]
    assert len(script) == 3


@pytest.mark.parametrize("text, message", [
    ("0.8 C\n0.9 H\n", "line 2 .*unknown key 'H'; valid: C D E F G A B"),
    ("0.8 C\n0.5 D\n", "line 2 .*not after ball 0's previous note"),
    ("0.8 C\n7.0 D\n", "line 2 .*outside the episode \\(0, 6\\] s"),
    ("0.8 C 2\n", "line 1 .*ball '2' is not one of this task's balls 0..1"),
    ("soon C\n", "line 1 .*time 'soon' is not a number"),
    ("0.8\n", "line 1 .*a note is"),
    ("# nothing\n", "the script has no notes"),
])
def test_malformed_scripts_name_the_line(text, message):
    with pytest.raises(ValueError, match=message):
        parse_script(text, n_balls=2, control_dt=0.004, max_steps=1500, source="my.txt")


def test_shipped_scripts_load_for_their_tasks_and_unknown_ones_list_them():
    assert {"scale", "twinkle", "two_voices"} <= set(SHIPPED_SCRIPTS)
    for name in ("scale", "twinkle"):
        assert len(make_task("music_single", script=name).fixed_script) >= 12
    duet = make_task("music_double", script="two_voices").fixed_script
    assert all(len(t) > 5 for t in duet.times)
    with pytest.raises(ValueError, match="no music script 'bach'.*scale"):
        load_script("bach", 1, 0.004, 1500)


def test_random_scripts_are_ordered_within_the_episode_and_reproducible():
    a = random_script(np.random.default_rng(3), 2, 1500, 150, (75, 200), 51)
    b = random_script(np.random.default_rng(3), 2, 1500, 150, (75, 200), 51)
    for j in range(2):
        assert np.array_equal(a.times[j], b.times[j]) and np.array_equal(a.keys[j], b.keys[j])
        gaps = np.diff(a.times[j])
        assert np.all((gaps >= 75) & (gaps <= 200)) and a.times[j][0] >= 150 and a.times[j][-1] <= 1500 - 51
        assert set(a.keys[j].tolist()) <= set(range(7))


# -- music: hits, reward, Omega -----------------------------------------------------------------------
def _music(**options):
    task = make_task("music_single", **options)
    solver = FakeSolver([[(0.5, 0.55, 0.32)]])
    _reset(task, solver)
    return task, solver


def test_a_hit_is_a_rising_edge_scored_against_the_target_note():
    task, solver = _music(script="scale")  # C at 0.8 s = step 200, D at step 300, ...
    cfg = task.config
    mu1, mu2, mu3, mu4 = cfg.hit_weights
    top = cfg.key_plane - task.half_height  # the centre height at which a ball touches the keys
    solver.p[0, 0] = (task.key_centers[1], top, 0.32)  # under D, touching: a hit at step 190
    out = task.evaluate(solver, np.array([190]))
    # scored against C (the target note): 10 steps early, one key off
    assert out.reward[0] == pytest.approx(mu1 - mu2 * 10 - mu3 * 1)
    assert out.metrics["hits"][0] == 1 and out.metrics["notes_played"][0] == 0  # a wrong key plays nothing
    out = task.evaluate(solver, np.array([191]))  # still touching: no new hit
    assert out.reward[0] == pytest.approx(-mu4) and out.metrics["hits"][0] == 1
    solver.p[0, 0, 1] = 0.55  # falls back, then hits D at step 305
    task.evaluate(solver, np.array([192]))
    solver.p[0, 0, 1] = top
    out = task.evaluate(solver, np.array([305]))
    assert out.reward[0] == pytest.approx(mu1 - mu2 * 5)
    assert out.metrics["notes_played"][0] == 1 and out.metrics["hit_precision"][0] == pytest.approx(0.5)
    assert out.metrics["timing_error"][0] == pytest.approx(5.0)
    # the next target is E at step 400, observed as its one-hot and the time to it (s)
    notes = out.observation[0, 6:14]
    np.testing.assert_allclose(notes, np.eye(7)[2].tolist() + [95 * 0.004], rtol=1e-5)


def test_a_note_is_missed_after_its_window_and_omega_needs_the_key_and_the_time():
    task, solver = _music(script="scale")
    cfg = task.config
    solver.p[0, 0] = (task.key_centers[0], 0.55, 0.32)  # under C, at the guide height, at rest
    out = task.evaluate(solver, np.array([200 - cfg.guide_window + 1]))  # within delta t of C's time
    assert out.metrics["in_subgoal"][0]
    w1, w2, w3 = cfg.guide_weights
    assert out.subgoal_reward[0] == pytest.approx(w1 + w2 + w3)  # at p* (below the key), at rest, in Omega
    assert out.subgoal_reward[0] > task.subgoal_atol
    out = task.evaluate(solver, np.array([200 + cfg.hit_window + 1]))  # C's window passed: missed
    assert out.metrics["hit_precision"][0] == 0 and task.target_notes()[1][0, 0] == 1  # the target is D
    assert not out.metrics["in_subgoal"][0]  # under C, but D is the target
    assert 0 < out.subgoal_reward[0] <= task.subgoal_atol  # the dense part alone
    assert out.reward[0] == pytest.approx(-cfg.hit_weights[3])


def test_music_bad_config_names_the_value(tmp_path):
    with pytest.raises(ValueError, match="one spout per ball: 2 balls, 1 spout_starts"):
        MusicConfig(n_bodies=2)
    with pytest.raises(ValueError, match="w3 = 0.3 must exceed"):
        MusicConfig(guide_weights=(0.25, 0.15, 0.3))
    script = tmp_path / "bad.txt"
    script.write_text("0.8 C\n1.2 X\n")
    with pytest.raises(ValueError, match="bad.txt, line 2 .*unknown key 'X'"):
        make_task("music_single", script=str(script))
    assert make_task("music_double").action_dim == 8  # four entries per spout


def test_fedg_takes_the_music_tasks_own_threshold():
    from fsc_torchrl.training.config import compose_config
    from fsc_torchrl.training.environment import specs_from_config

    cfg = compose_config(["env=music_double", "fedg=on", "features=pooled"])
    specs = specs_from_config(cfg)
    assert specs.subgoal_atol == pytest.approx(2 * (0.25 + 0.15))
    assert specs.fedg_subgoal_atol(cfg.fedg) == pytest.approx(0.8)
    cfg.fedg.subgoal_atol = 0.1  # an explicit setting wins
    assert specs.fedg_subgoal_atol(cfg.fedg) == pytest.approx(0.1)
    assert specs_from_config(compose_config(["env=transport_x", "fedg=on"])).subgoal_atol == 0.0


# -- the simulator ------------------------------------------------------------------------------------
def test_the_keyboard_stops_the_ball_and_the_heuristic_plays_a_note():
    env = make_env("music_single", num_envs=2, seed=0, script="scale")
    policy = make_heuristic(env)
    assert isinstance(policy, MusicHeuristic)
    td = env.reset()
    top = []
    for _ in range(330):  # C is due at step 200
        td = env.step(policy(td))["next"]
        top.append(env.solver.body_state()["position"][:, 0, 1] + env.task.half_height)
        assert not td["done"].any()
    # the collider holds every ball top below the key plane (to within a fraction of a cell)
    assert np.max(top) <= env.task.config.key_plane + 0.25 * env.task.scene.dx, np.max(top)
    assert td["metrics", "notes_played"].min() >= 1, td["metrics", "notes_played"]


def test_transport_heuristic_reaches_targets():
    env = make_env("transport_x", num_envs=2, seed=0)
    policy = make_heuristic(env)
    assert isinstance(policy, TransportHeuristic)
    td = env.reset()
    for _ in range(250):
        td = env.step(policy(td))["next"]
        assert not td["done"].any()
    assert td["metrics", "targets_reached"].min() >= 1


def test_frames_mark_the_target_key_and_flash_a_hit():
    task, solver = _music(script="scale")
    task.evaluate(solver, np.array([100]))  # target C at step 200, no hit yet
    blank = np.full((1, 96, 160, 3), 245, dtype=np.uint8)  # 10 px per 0.1 m
    frames = task.decorate_frames(blank, (1.6, 0.96, 0.64))
    assert np.array_equal(blank, np.full_like(blank, 245))  # the input is left as it was
    keyboard_rows = slice(0, 96 - 80)  # the key plane at y 0.8 m
    c_key = frames[0, keyboard_rows, 47:55]  # C spans x 0.45-0.564 m: columns 45-56, inside the lines
    d_key = frames[0, keyboard_rows, 59:66]
    assert np.all(c_key != 245) and np.all(d_key == 245)
    assert np.all(frames[0, 16:, :] == 245)  # nothing below the keyboard
    solver.p[0, 0] = (task.key_centers[0], task.config.key_plane - task.half_height, 0.32)
    task.evaluate(solver, np.array([200]))  # C played on time: its key flashes green
    frames = task.decorate_frames(blank, (1.6, 0.96, 0.64))
    assert tuple(frames[0, 5, 50]) == (40, 180, 60)
    assert task.hit_log(0) == [(200, 0, 0, True)]


def test_the_note_plot_is_written(tmp_path):
    from fsc_torchrl.envs.music_scripts import KEY_NAMES
    from fsc_torchrl.training.plots import plot_music_notes

    script = load_script("twinkle", 1, 0.004, 1500)
    out = plot_music_notes(script, [(200, 0, 0, True), (310, 0, 3, False)], 0.004, tmp_path / "roll.png", 1500,
                           KEY_NAMES)
    assert out.stat().st_size > 1000


def test_transport_frames_mark_the_target():
    task = make_task("transport_x")
    _reset(task, FakeSolver([[(0.85, 0.55, 0.32)]]))
    task._target[:] = (0.8, 0.48, 0.32)
    frames = task.decorate_frames(np.full((1, 96, 160, 3), 245, dtype=np.uint8), (1.6, 0.96, 0.64))
    marked = np.argwhere(np.any(frames[0] != 245, axis=-1))
    # a square of side 2 x 0.04 m around (0.8, 0.48) m at 100 px/m: columns 76-84, rows 44-52
    assert marked[:, 1].min() == 76 and marked[:, 1].max() == 84
    assert marked[:, 0].min() == 44 and marked[:, 0].max() == 52


def test_unknown_options_list_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['tempo'\] for env 'music_single'; valid: .*'script'"):
        make_task("music_single", tempo=2)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['script'\] for env 'transport_x'; valid: .*'variant'"):
        make_task("transport_x", script="scale")


def test_a_partial_reset_redraws_only_that_envs_script_and_target():
    task = make_task("music_single")
    solver = FakeSolver([[(0.6, 0.55, 0.32)], [(0.7, 0.55, 0.32)]])
    _reset(task, solver, seed=0)
    before = task.scripts()
    task.on_reset(solver, np.array([1]), [np.random.default_rng(99)])
    after = task.scripts()
    assert after[0] is before[0] and not np.array_equal(after[1].times[0], before[1].times[0])
    transport = make_task("transport_x")
    _reset(transport, solver, seed=0)
    kept = transport.targets[0].copy()
    transport.on_reset(solver, np.array([1]), [np.random.default_rng(99)])
    np.testing.assert_array_equal(transport.targets[0], kept)
