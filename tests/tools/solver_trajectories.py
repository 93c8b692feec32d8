"""Bit-identical check of a solver change: run fixed cases and save every state, or compare.

A refactor of ``fsc_torchrl/sim`` must leave the physics unchanged to the last bit. Taichi reads
the source when it compiles kernels, so save from a frozen copy of the package before editing:

    cp -r fsc_torchrl /tmp/fsc_before/ && cd /tmp
    python <checkout>/tests/tools/solver_trajectories.py --package /tmp/fsc_before save /tmp/solver_before
    # ... edit the solver ...
    python <checkout>/tests/tools/solver_trajectories.py compare /tmp/solver_before

Cases: the 2D scoop scene with shared and two-phase coupling under the env_parallel and
particle_parallel schedules (shared also private_grids), soft (elastic) balls, the squeeze walls,
the 3D balance scene's spout (env_parallel and private_grids); every particle array, body,
driver, wall and spout state and the sampled velocity field after every step (``np.array_equal``).
Not a pytest test: floating-point results are only reproducible on one machine and build.
"""
import os
import sys

if len(sys.argv) > 2 and sys.argv[1] == "--package":
    # import fsc_torchrl from the frozen copy: an editable install's import hook comes before
    # sys.path (so PYTHONPATH alone would silently run the edited checkout)
    sys.meta_path = [f for f in sys.meta_path if "__editable__" not in getattr(f, "__module__", "")]
    sys.path.insert(0, sys.argv[2])
    del sys.argv[1:3]

import numpy as np
import fsc_torchrl
print("fsc_torchrl from", os.path.dirname(fsc_torchrl.__file__))
from fsc_torchrl.sim.runtime import init_taichi
init_taichi(arch="cpu", threads=1)
from fsc_torchrl.sim import MPMSolver, ElasticMaterial
from fsc_torchrl.sim.scenes import ScoopScene, SqueezeScene, BalanceScene

def snapshot(s):
    out = {}
    for k, v in s.particles(env=None).items():
        out["p_" + k] = np.asarray(v)
    for prefix, st in (("body_", s.body_state()), ("drv_", s.driver_state()), ("wall_", s.wall_state()),
                       ("spout_", s.spout_state())):
        for k, v in st.items():
            out[prefix + k] = np.asarray(v)
    out["vel_field"] = s.velocity_field()
    out["unstable"] = s.unstable
    return out

def run_case(name):
    n_envs, steps = 2, 30
    if name.startswith("scoop"):
        _, coupling, schedule = name.split("-")
        spec = ScoopScene(quality=1.0)
    elif name == "soft-shared-env_parallel":
        coupling, schedule = "shared", "env_parallel"
        spec = ScoopScene(quality=1.0, soft_balls=ElasticMaterial(density=1.8, youngs_modulus=400.0, poisson_ratio=0.2))
    elif name == "squeeze":
        coupling, schedule = "shared", "env_parallel"
        spec = SqueezeScene(quality=1.0)
    elif name.startswith("paper3d"):
        schedule = name.split("-")[1] if "-" in name else "env_parallel"
        coupling, n_envs, steps = "shared", 1, 10
        spec = BalanceScene(quality=1.0)
    layout, state0 = spec.build(np.random.default_rng(0))
    states = [state0] + [spec.build(np.random.default_rng(k))[1] for k in range(1, n_envs)]
    cfg = spec.solver_config(schedule, rigid_coupling=coupling)
    s = MPMSolver(layout, cfg, num_envs=n_envs)
    s.reset(states)
    rng = np.random.default_rng(123)
    if s.spouts.n:
        s.set_spout_commands(*spec.spout_commands(n_envs))
    frames = []
    for t in range(steps):
        if s.drivers.n:
            s.set_driver_commands(*spec.driver_commands(rng.uniform(-1, 1, (n_envs, 3))))
        if s.walls.n:
            s.set_wall_commands(rng.uniform(-30, 30, (n_envs, s.walls.n)).astype(np.float32))
        s.step()
        frames.append(snapshot(s))
    return frames, s.describe()

CASES = ["scoop-shared-env_parallel", "scoop-shared-particle_parallel", "scoop-two_phase-env_parallel",
         "scoop-two_phase-particle_parallel", "soft-shared-env_parallel", "squeeze", "paper3d",
         "scoop-shared-private_grids", "paper3d-private_grids"]

if __name__ == "__main__":
    mode, folder, names = sys.argv[1], sys.argv[2], sys.argv[3:] or CASES
    if mode not in ("save", "compare"):
        raise SystemExit(f"unknown mode {mode!r}; valid: save, compare")
    os.makedirs(folder, exist_ok=True)
    for name in names:
        if name not in CASES:
            raise SystemExit(f"unknown case {name!r}; valid: {CASES}")
        frames, desc = run_case(name)
        path_before = os.path.join(folder, f"{name}.npz")
        flat = {f"{t:03d}/{k}": v for t, f in enumerate(frames) for k, v in f.items()}
        if mode == "save":
            np.savez(path_before, **flat)
            print(name, "saved", len(flat), "arrays", desc["rigid_coupling"], desc["schedule"],
                  "unstable", frames[-1]["unstable"].tolist(), flush=True)
        else:
            ref = np.load(path_before)
            bad = [k for k in ref.files if k not in flat or not np.array_equal(ref[k], flat[k])]
            extra = [k for k in flat if k not in ref.files]
            print(name, "IDENTICAL" if not bad and not extra else f"DIFFER {len(bad)} arrays, first {bad[:5]} extra {extra[:3]}",
                  f"({len(ref.files)} arrays compared)", flush=True)
