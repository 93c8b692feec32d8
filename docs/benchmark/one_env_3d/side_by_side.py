"""One paper-quality 3D env (the paper3d scene: the balance tasks' grid and 20 000-particle pool)
under the CPU schedules and the fluid sort, side by side in one process (issue 14 item 9).

Four solvers from the same state: (env_parallel, no sort) -- the default before 2026-12-23 --,
(env_parallel, sort every 10 steps), (private_grids, no sort), (private_grids, sort every 10).
Each is warmed up until the spout's pool stops growing (recycle=false: until it is empty), then
20 more steps, so an unsorted pool is as scattered as a task's after its first steps; then they
take turns, ``blocks`` times ``steps`` control steps each, so that a slow spell of this shared
machine falls on all of them. Written: per configuration the fastest and the median block (ms
per control step) and the median over blocks of (old default's block / this one's block).

    python docs/benchmark/one_env_3d/side_by_side.py --recycle false --out docs/benchmark/one_env_3d/full_pool.json
    python docs/benchmark/one_env_3d/side_by_side.py --recycle true --out docs/benchmark/one_env_3d/recycling.json
"""

import argparse
import dataclasses
import json
import time

import numpy as np
import taichi as ti

from fsc_torchrl.sim import MPMSolver, init_taichi
from fsc_torchrl.sim.benchmark import SceneStepper, active_fluid, warm_up_until_pool_fills
from fsc_torchrl.sim.scenes import get_scene

CONFIGS = (("env_parallel", 0), ("env_parallel", 10), ("private_grids", 0), ("private_grids", 10))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--recycle", choices=("true", "false"), default="false")
    parser.add_argument("--blocks", type=int, default=16)
    parser.add_argument("--steps", type=int, default=5, help="control steps per block")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    init_taichi("cpu", threads=args.threads)
    spec = get_scene("paper3d")
    if args.recycle == "false":
        spec = spec.without_recycling()
    runs = []
    for schedule, sort_every in CONFIGS:
        layout, state = spec.build(np.random.default_rng(0))
        config = dataclasses.replace(spec.solver_config(schedule), sort_every=sort_every)
        solver = MPMSolver(layout, config, num_envs=1)
        solver.reset([state])
        step = SceneStepper(spec, solver, seed=0)
        warm_up_until_pool_fills(solver, step, max_steps=150)
        for _ in range(20):
            step()
        runs.append((schedule, sort_every, solver, step, []))
    for _ in range(args.blocks):
        for _, _, solver, step, times in runs:
            ti.sync()
            start = time.perf_counter()
            for _ in range(args.steps):
                step()
            ti.sync()
            times.append(1000.0 * (time.perf_counter() - start) / args.steps)
    old = np.asarray(runs[0][4])
    result = {"scene": "paper3d", "recycle": args.recycle == "true", "threads": args.threads, "blocks": args.blocks,
              "steps_per_block": args.steps, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "results": []}
    for schedule, sort_every, solver, _, times in runs:
        result["results"].append({
            "schedule": schedule, "sort_every": sort_every,
            "ms_per_step_fastest_block": round(min(times), 1),
            "ms_per_step_median_block": round(float(np.median(times)), 1),
            "median_speedup_over_old_default": round(float(np.median(old / np.asarray(times))), 2),
            "active_fluid": int(active_fluid(solver)[0]), "unstable": bool(solver.unstable[0])})
    print(json.dumps(result))
    if args.out:
        with open(args.out, "w") as f:
            f.write(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
