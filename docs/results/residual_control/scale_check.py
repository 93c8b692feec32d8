"""How much random residual the scoop_target_balls heuristic tolerates (the choice of residual.scale).

    python docs/results/residual_control/scale_check.py 0 0.1 0.2 0.3 0.5

Per scale: 48 episodes (6 rounds of 8 envs, seed 12345) of clip(h(s) + scale * U[-1, 1]^3), the
heuristic plus uniform random residuals, as the warm-up of a residual run acts; mean ± s.e.
"""

import sys
import time

import numpy as np
import torch
from torchrl.envs import TransformedEnv

from fsc_torchrl.envs import make_env
from fsc_torchrl.envs.residual import ResidualAction
from fsc_torchrl.sim import init_taichi

TASK, NUM_ENVS, ROUNDS = "scoop_target_balls", 8, 6

init_taichi("cpu", threads=1)
torch.manual_seed(0)
for scale in [float(s) for s in sys.argv[1:]]:
    base = make_env(TASK, num_envs=NUM_ENVS, seed=12345)
    # scale 0: the heuristic alone (a residual of 1e-9 leaves its actions as they are)
    env = TransformedEnv(base, ResidualAction(base, scale=scale if scale > 0 else 1e-9))
    returns, start = [], time.time()
    for _ in range(ROUNDS):
        td, total = env.reset(), torch.zeros(NUM_ENVS)
        for _ in range(int(base.task.max_steps)):
            td = env.step(td.set("action", torch.rand(NUM_ENVS, 3) * 2 - 1))
            total += td["next", "reward"].reshape(-1)
            td = td["next"]
        returns.append(total)
    returns = torch.cat(returns).numpy()
    print(f"scale {scale}: {returns.mean():.1f} ± {returns.std() / np.sqrt(len(returns)):.1f} "
          f"({len(returns)} episodes, {time.time() - start:.0f} s)", flush=True)
    base.close()
