"""NStepTransitionBuilder on hand-built collector batches and on a real TorchRL Collector.

Hand-built steps carry a unique id: root ``observation = id``, ``("next", "observation") =
id + 0.5``, ``action = 10 * id``, ``("next", "reward") = 100 * id``; so every level of a row says
which step it came from.
"""

import pytest
import torch
from tensordict import TensorDict

from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import StepCounter, TransformedEnv
from torchrl.modules import RandomPolicy

from fsc_torchrl.data import NStepTransitionBuilder, next_level_key
from countdown_env import CountdownEnv

NEXT_MARK = 0.5
NO_STEP = -1


def make_batch(ids, done=None, terminated=None, traj=None):
    """A collector-like ``[E, T]`` batch from step ids ``[E, T]`` and flags (lists of lists)."""
    ids = torch.as_tensor(ids, dtype=torch.float32)
    shape = ids.shape
    as_flag = lambda x: torch.zeros(*shape, 1, dtype=torch.bool) if x is None else torch.as_tensor(x, dtype=torch.bool).reshape(*shape, 1)
    done = as_flag(done)
    terminated = as_flag(terminated) & done if terminated is not None else done.clone()
    td = TensorDict(
        {
            "observation": ids.unsqueeze(-1),
            "action": 10 * ids.unsqueeze(-1),
            "next": {
                "observation": ids.unsqueeze(-1) + NEXT_MARK,
                "reward": 100 * ids.unsqueeze(-1),
                "done": done,
                "terminated": terminated,
                "truncated": done & ~terminated,
            },
        },
        list(shape),
    )
    if traj is not None:
        td["collector", "traj_ids"] = torch.as_tensor(traj, dtype=torch.long)
    return td


def row_ids(rows, level):
    """Step id behind level ``level`` of each row (NO_STEP where the level is invalid)."""
    block = rows.get(next_level_key(level))
    ids = block["observation"][:, 0] - NEXT_MARK
    return torch.where(block["transition_valid"][:, 0], ids, torch.full_like(ids, NO_STEP)).long().tolist()


def by_root(rows, n):
    """{root id: [id at level 2, ..., id at level n]}."""
    roots = rows["observation"][:, 0].long().tolist()
    out = {}
    for r, root in enumerate(roots):
        assert root not in out, f"step {root} emitted twice"
        out[root] = [row_ids(rows[r : r + 1], k)[0] for k in range(2, n + 1)]
    return out


def test_one_env_no_done_rows_complete_across_batches():
    builder = NStepTransitionBuilder(2)
    rows1 = builder(make_batch([[0, 1, 2, 3]]))
    assert by_root(rows1, 2) == {0: [1], 1: [2], 2: [3]}
    assert builder.pending == 1  # step 3 waits for step 4
    rows2 = builder(make_batch([[4, 5, 6]]))
    assert by_root(rows2, 2) == {3: [4], 4: [5], 5: [6]}
    # level 1 carries a_{t+1}, level 2 r_{t+1}
    torch.testing.assert_close(rows2["next", "action"][:, 0], 10 * torch.tensor([4.0, 5.0, 6.0]))
    torch.testing.assert_close(rows2["next", "next", "reward"][:, 0], 100 * torch.tensor([4.0, 5.0, 6.0]))
    tail = builder.flush()
    assert by_root(tail, 2) == {6: [NO_STEP]}
    assert builder.pending == 0 and builder.flush() is None


@pytest.mark.parametrize("terminated", [True, False], ids=["terminated", "truncated"])
def test_episode_end_stops_the_row_and_is_not_lost(terminated):
    done = [[0, 1, 0, 0]]
    rows = NStepTransitionBuilder(2)(make_batch([[0, 1, 10, 11]], done=done, terminated=done if terminated else [[0, 0, 0, 0]]))
    got = by_root(rows, 2)
    # step 0 -> 1 is one episode; step 1 ended it, so its row has no s''; 10 starts a new episode
    assert got == {0: [1], 1: [NO_STEP], 10: [11]}
    last = rows[rows["observation"][:, 0] == 1]
    assert last["next", "terminated"].item() is terminated and last["next", "done"].item()
    # invalid levels are zero-filled: nothing of the next episode leaks into the row
    assert (last["next", "next", "observation"] == 0).all() and (last["next", "action"] == 0).all()
    assert (last["next", "next", "reward"] == 0).all()


def test_row_whose_episode_ended_in_the_batch_is_returned_at_once():
    builder = NStepTransitionBuilder(2)
    rows = builder(make_batch([[0, 1, 2, 3]], done=[[0, 0, 0, 1]]))
    assert by_root(rows, 2) == {0: [1], 1: [2], 2: [3], 3: [NO_STEP]}
    assert builder.pending == 0 and builder.flush() is None
    builder(make_batch([[0, 1, 2, 3]], done=[[0, 0, 0, 1]]))
    rows = builder(make_batch([[20, 21]]))  # the new episode does not touch step 3
    assert by_root(rows, 2) == {20: [21]}


def test_multiple_envs_are_never_paired():
    builder = NStepTransitionBuilder(2)
    rows = builder(make_batch([[0, 1, 2], [100, 101, 102]], done=[[0, 0, 0], [1, 0, 0]]))
    assert by_root(rows, 2) == {0: [1], 1: [2], 100: [NO_STEP], 101: [102]}
    rows = builder(make_batch([[3, 4], [103, 104]]))
    assert by_root(rows, 2) == {2: [3], 3: [4], 102: [103], 103: [104]}


def test_trajectory_change_without_done_is_not_crossed():
    # e.g. reset_at_each_iter: the collector renews traj ids but writes no done flag
    builder = NStepTransitionBuilder(2)
    builder(make_batch([[0, 1]], traj=[[7, 7]]))
    rows = builder(make_batch([[50, 51]], traj=[[8, 8]]))
    assert by_root(rows, 2) == {1: [NO_STEP], 50: [51]}
    # without traj ids only the done flags separate episodes
    plain = NStepTransitionBuilder(2, traj_key=None)
    plain(make_batch([[0, 1]], traj=[[7, 7]]))
    assert by_root(plain(make_batch([[50, 51]], traj=[[8, 8]])), 2)[1] == [50]


def test_three_steps_validity_chain():
    builder = NStepTransitionBuilder(3)
    rows = builder(make_batch([[0, 1, 2, 3, 4]], done=[[0, 0, 1, 0, 0]]))
    # 0: s1, s2 both in the episode; 1: s2 ok, then the episode ends at step 2
    assert by_root(rows, 3) == {0: [1, 2], 1: [2, NO_STEP], 2: [NO_STEP, NO_STEP]}
    assert builder.pending == 2  # steps 3 and 4 wait for steps 5 and 6
    rows = builder(make_batch([[5, 6, 7]]))
    assert by_root(rows, 3) == {3: [4, 5], 4: [5, 6], 5: [6, 7]}
    assert rows["next", "next", "next"]["transition_valid"].all()
    assert by_root(builder.flush(), 3) == {6: [7, NO_STEP], 7: [NO_STEP, NO_STEP]}


def test_every_step_is_emitted_exactly_once_over_many_short_batches():
    g = torch.Generator().manual_seed(0)
    envs, steps, batches, n = 3, 2, 7, 3  # batches shorter than n - 1 + 1
    builder = NStepTransitionBuilder(n)
    seen, next_id = [], 0
    for b in range(batches):
        ids = torch.arange(next_id, next_id + envs * steps).reshape(envs, steps)
        next_id += envs * steps
        done = torch.rand(envs, steps, generator=g) < 0.3
        rows = builder(make_batch(ids, done=done))
        seen += rows["observation"][:, 0].long().tolist()
    tail = builder.flush()
    seen += [] if tail is None else tail["observation"][:, 0].long().tolist()
    assert sorted(seen) == list(range(next_id))


def test_one_step_rows_are_the_transitions():
    batch = make_batch([[0, 1, 2]], done=[[0, 1, 0]])
    rows = NStepTransitionBuilder(1)(batch)
    assert rows.shape == (3,)
    torch.testing.assert_close(rows["next", "observation"], batch["next", "observation"].reshape(3, 1))
    assert rows["next", "transition_valid"].all() and ("next", "next") not in rows.keys(True)


def test_time_major_output_and_other_batch_layouts():
    builder = NStepTransitionBuilder(2)
    rows = builder(make_batch([[0, 1, 2], [10, 11, 12]]))
    assert rows["observation"][:, 0].tolist() == [0, 10, 1, 11]
    single = NStepTransitionBuilder(2)(make_batch([[0, 1, 2]])[0])  # [T]: an unbatched env
    assert by_root(single, 2) == {0: [1], 1: [2]}
    stacked = make_batch([[0, 1], [10, 11], [20, 21], [30, 31]]).reshape(2, 2, 2)  # [workers, envs, T]
    assert by_root(NStepTransitionBuilder(2)(stacked), 2) == {0: [1], 10: [11], 20: [21], 30: [31]}


def test_state_dict_round_trip():
    first, second = make_batch([[0, 1, 2]], done=[[0, 0, 0]]), make_batch([[3, 4]])
    a = NStepTransitionBuilder(3)
    a(first)
    b = NStepTransitionBuilder(3)
    b.load_state_dict(a.state_dict())
    assert b.pending == a.pending == 2
    assert (a(second) == b(second)).all()
    with pytest.raises(ValueError, match="num_steps"):
        NStepTransitionBuilder(2).load_state_dict(a.state_dict())


def test_rows_extend_a_replay_buffer_across_calls():
    builder = NStepTransitionBuilder(2)
    rb = ReplayBuffer(storage=LazyTensorStorage(100), batch_size=4)
    for start in (0, 3, 6):
        rb.extend(builder(make_batch([[start, start + 1, start + 2]], done=[[0, 0, int(start == 3)]])))
    rb.extend(builder.flush())  # step 8 was waiting for step 9
    assert len(rb) == 9
    assert rb.sample()["next", "next", "transition_valid"].shape == (4, 1)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="num_steps"):
        NStepTransitionBuilder(0)
    with pytest.raises(ValueError, match="done"):
        NStepTransitionBuilder(2)(make_batch([[0, 1]]).exclude(("next", "done")))
    builder = NStepTransitionBuilder(2)
    builder(make_batch([[0, 1]]))
    with pytest.raises(ValueError, match="env rows"):
        builder(make_batch([[0, 1], [2, 3]]))
    rows = NStepTransitionBuilder(2)(make_batch([[0, 1, 2]]))
    with pytest.raises(ValueError, match="raw collector batches"):
        NStepTransitionBuilder(2)(rows.unsqueeze(0))


# -- with a real collector -----------------------------------------------------------------
def test_collector_rows_follow_episodes_and_lose_nothing():
    env = TransformedEnv(CountdownEnv(3, action_dim=1), StepCounter(max_steps=4))  # env 1, 2 are truncated at 4
    collector = Collector(env, RandomPolicy(env.action_spec), frames_per_batch=3 * 4, total_frames=3 * 4 * 5,
                          auto_register_policy_transforms=False)
    builder = NStepTransitionBuilder(2)
    chunks = [builder(batch) for batch in collector]
    chunks.append(builder.flush())
    collector.shutdown()
    rows = torch.cat([c for c in chunks if c is not None and c.numel()])
    assert rows.numel() == 3 * 4 * 5  # every frame is the first element of one row
    valid = rows["next", "next", "transition_valid"][:, 0]
    # a valid s'' is the next step of the same trajectory: step counts +1, s'' = s' + 1
    assert (rows["next", "next", "step_count"][valid] == rows["next", "step_count"][valid] + 1).all()
    assert (rows["next", "next", "observation"][valid] == rows["next", "observation"][valid] + 1).all()
    # no row continues past an episode end, and every row that could continue does
    assert not (valid & rows["next", "done"][:, 0]).any()
    # rows without s'' that did not end an episode: only the flushed last step of each env
    assert (~valid & ~rows["next", "done"][:, 0]).sum() <= 3
    truncated = rows["next", "truncated"][:, 0]
    assert truncated.any() and rows["next", "terminated"][:, 0].any()
