"""Train with a probe of the actor and critic every 5 batches, written as JSON lines.

    python docs/results/actor_saturation/diagnose.py <run_dir> <out.jsonl> experiment=cpu/squeeze_double_walls algo=td3 [overrides]

Per probe, on 512 replay rows: the pre-tanh output u of each actor (mean |u|, 95th percentile),
the fraction of action entries beyond 95% of the range and of actions in a corner of the box
(every entry beyond 95%), the mean action, and the first critic's Q at the actor's action, at the
stored action, at uniform random actions, at the box's centre and at its corners (best corner
per state, then the mean). The training itself is recipes/train.py's (fsc_torchrl.training.Trainer).
"""

import itertools
import json
import sys

import torch

from fsc_torchrl.training.config import compose_config
from fsc_torchrl.training.trainer import Trainer

EVERY_BATCHES = 5
PROBE_ROWS = 512


def _actor_twins(loss):
    params = loss.actor_network_params
    return [params[i] for i in range(params.batch_size[0])] if params.batch_dims else [params]


def probe(trainer) -> dict:
    loss = trainer.algorithm.loss
    rows = trainer.sampler.sample(PROBE_ROWS)
    obs = rows["observation"]
    record = {"frames": trainer.counters.frames, "updates": trainer.counters.updates}
    with torch.no_grad():
        twins = _actor_twins(loss)
        for i, params in enumerate(twins):
            with params.to_module(loss.actor_network):
                mlp, squash = loss.actor_network.module  # nn.Sequential(MLP, ScaledTanh)
                u = mlp(obs)
                a = squash(u)
            record[f"a{i}_pretanh_absmean"] = u.abs().mean().item()
            record[f"a{i}_pretanh_p95"] = u.abs().quantile(0.95).item()
            record[f"a{i}_sat_frac"] = (a.abs() > 0.95).float().mean().item()
            record[f"a{i}_corner_frac"] = (a.abs() > 0.95).all(-1).float().mean().item()
            record[f"a{i}_mean"] = a.mean(0).tolist()
        critic_params = loss.qvalue_network_params[0]

        def q(actions):
            td = rows.select("observation").clone()
            td.set("action", actions)
            with critic_params.to_module(loss.qvalue_network):
                return loss.qvalue_network(td)["state_action_value"].squeeze(-1)

        with twins[0].to_module(loss.actor_network):
            pi = loss.actor_network(rows.select("observation").clone())["action"]
        corners = torch.tensor(list(itertools.product([-1.0, 1.0], repeat=pi.shape[-1])))
        q_corners = torch.stack([q(c.expand_as(pi)) for c in corners])
        record.update(q_pi=q(pi).mean().item(), q_data=q(rows["action"]).mean().item(),
                      q_rand=q(torch.rand_like(pi) * 2 - 1).mean().item(), q_center=q(torch.zeros_like(pi)).mean().item(),
                      q_corner_max=q_corners.max(0).values.mean().item(), q_corner_mean=q_corners.mean().item(),
                      reward_mean=rows["next", "reward"].mean().item())
    return record


def main(run_dir: str, out: str, *overrides: str) -> None:
    cfg = compose_config([f"run_dir={run_dir}", "progress_bar=false", *overrides])
    with open(out, "w") as fh:
        def on_batch(trainer):
            if trainer.counters.frames >= int(cfg.optim.learning_starts) and trainer.counters.batches % EVERY_BATCHES == 0:
                fh.write(json.dumps(probe(trainer)) + "\n")
                fh.flush()

        print(json.dumps(Trainer(cfg, on_batch=on_batch).run()))


if __name__ == "__main__":
    main(*sys.argv[1:])
