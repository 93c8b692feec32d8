"""solver_pool: a solver nobody holds any more serves the next request for the same scene, and
after its reset it holds exactly what a new solver holds after the same reset (every Taichi
field), so it steps as a new one does; a solver still held, or one of another scene, config or
env count, is never handed out."""

import dataclasses
import gc

import numpy as np
import pytest
import torch
from taichi.lang.field import Field

from fsc_torchrl import keys
from fsc_torchrl.envs import make_env
from fsc_torchrl.sim import MPMSolver
from fsc_torchrl.sim import solver_pool
from fsc_torchrl.sim.solver_pool import SolverPool

from test_solver import CONFIG, mixed_scene, spoon_commands


def taichi_fields(obj, prefix="solver", seen=None) -> dict:
    """Every Taichi field reachable from ``obj`` through attributes, lists and tuples of the
    simulation's own objects, as NumPy arrays by attribute path."""
    seen = set() if seen is None else seen
    out = {}
    if id(obj) in seen:
        return out
    seen.add(id(obj))
    items = vars(obj).items() if hasattr(obj, "__dict__") else enumerate(obj)
    for name, value in items:
        path = f"{prefix}.{name}"
        if isinstance(value, Field):
            out.setdefault(path, value.to_numpy())
        elif isinstance(value, (list, tuple)) or type(value).__module__.startswith("fsc_torchrl.sim"):
            out.update({k: v for k, v in taichi_fields(value, path, seen).items() if k not in out})
    return out


def assert_same_fields(reused, new):
    a, b = taichi_fields(reused), taichi_fields(new)
    assert a.keys() == b.keys()
    differ = [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)]
    assert not differ, f"fields of the reused solver that a new one does not hold after the same reset: {differ}"


def run(solver, steps):
    for _ in range(steps):
        solver.set_driver_commands(*spoon_commands(solver.num_envs))
        solver.step()


VARIANTS = {  # together: every schedule, both couplings and the particle sort's scratch
    "private_grids_sorted": dict(schedule="private_grids", sort_every=1),
    "two_phase": dict(schedule="env_parallel", rigid_coupling="two_phase"),
    "particle_parallel": dict(schedule="particle_parallel"),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_a_reused_solver_after_reset_holds_and_does_what_a_new_one_does(variant):
    config = dataclasses.replace(CONFIG, **VARIANTS[variant])
    layout = mixed_scene(0)[0]
    pool = SolverPool()
    used = pool.acquire(layout, config, 2)
    used.reset([mixed_scene(s)[1] for s in (1, 2)])
    run(used, 5)  # grids, boxes, sort scratch and commands now hold this use's values
    used_id = id(used)
    del used

    reused = pool.acquire(layout, config, 2)
    assert id(reused) == used_id and (pool.built, pool.reused) == (1, 1)
    with pytest.raises(RuntimeError, match="never reset"):
        reused.step()  # like a new solver, it waits for its reset
    new = MPMSolver(layout, config, 2)
    states = [mixed_scene(s)[1] for s in (3, 4)]
    reused.reset(states)
    new.reset(states)
    assert_same_fields(reused, new)
    run(reused, 3)
    run(new, 3)
    a, b = reused.particles(None), new.particles(None)
    np.testing.assert_allclose(a["x"], b["x"], atol=1e-6)
    np.testing.assert_allclose(a["v"], b["v"], atol=1e-5)
    np.testing.assert_allclose(reused.body_state()["position"], new.body_state()["position"], atol=1e-6)


def test_a_solver_still_held_or_of_another_request_is_never_handed_out():
    layout = mixed_scene(0)[0]
    pool = SolverPool()
    held = pool.acquire(layout, CONFIG, 1)
    holder = [held]
    del held
    other = pool.acquire(layout, CONFIG, 1)  # the first is still in `holder`
    assert other is not holder[0] and pool.built == 2
    other_id = id(other)
    del other
    assert pool.acquire(layout, CONFIG, 2) is not None and pool.built == 3  # another env count
    assert pool.acquire(layout, dataclasses.replace(CONFIG, substeps=5), 1) is not None
    assert pool.built == 4  # another config
    assert pool.reused == 0
    again = pool.acquire(layout, CONFIG, 1)  # `other` is free now
    assert pool.reused == 1 and id(again) == other_id
    del again
    pool.enabled = False  # what set_solver_reuse(False) does to the process's pool
    pool.clear()
    assert pool.acquire(layout, CONFIG, 1) is not None and (pool.built, pool.reused) == (5, 1)


def test_an_env_built_again_gets_the_solver_of_one_gone_and_rolls_out_like_a_new_env():
    kwargs = dict(quality="small", num_envs=2)
    first = make_env("squeeze_single_wall", seed=0, **kwargs)
    first.rollout(3, break_when_any_done=False)
    solver_id = id(first.solver)
    del first
    gc.collect()
    reused_before = solver_pool.POOL.reused
    again = make_env("squeeze_single_wall", seed=7, **kwargs)
    assert id(again.solver) == solver_id and solver_pool.POOL.reused == reused_before + 1
    new = make_env("squeeze_single_wall", seed=7, **kwargs)  # `again` holds the pooled one
    assert new.solver is not again.solver
    actions = torch.rand(6, 2, again.action_spec.shape[-1]) * 2 - 1
    runs = []
    for env in (again, new):
        td, steps = env.reset(), []
        for a in actions:
            td = env.step(td.set("action", a))["next"]
            steps.append(td.select(keys.OBSERVATION, keys.FLUID_VELOCITY, "reward").clone())
        runs.append(torch.stack(steps))
    torch.testing.assert_close(runs[0], runs[1], atol=1e-5, rtol=0)
