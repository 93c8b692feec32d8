"""Held-out relative error of the shipped small 2D encoders per validation split, against the
encoders shipped before (read from git), PCA with 128 components fitted on the same training
frames, and the mean field. Needs the field stores of recipes/collect_fields.py (outputs/fields/).

    python docs/results/encoders/compare_small_2d.py --before 475a560 --out docs/results/encoders/small_2d_2026-12-23.json
"""

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import torch

from fsc_torchrl.features.checkpoint import load_autoencoder
from fsc_torchrl.features.dataset import FieldStore
from fsc_torchrl.features.pretrained import PACKAGE_DIR
from fsc_torchrl.features.training import mean_field, relative_error

FAMILIES = {"scoop": ["scoop_balls", "scoop_target_balls"], "squeeze": ["squeeze_double_walls", "squeeze_single_wall"]}
PCA_COMPONENTS = 128  # the encoders' latent size


def _encoder_at(commit: str, name: str):
    blob = subprocess.run(["git", "show", f"{commit}:fsc_torchrl/features/pretrained/{name}"], check=True,
                          capture_output=True).stdout
    with tempfile.TemporaryDirectory() as tmp:  # load_autoencoder reads a file
        path = Path(tmp) / name
        path.write_bytes(blob)
        return load_autoencoder(path)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--before", required=True, help="git commit of the previously shipped encoders")
    p.add_argument("--fields", default="outputs/fields")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    torch.set_num_threads(1)
    out = {}
    for family, envs in FAMILIES.items():
        name = f"{family}_small.pt"
        now, before = load_autoencoder(PACKAGE_DIR / name), _encoder_at(args.before, name)
        stores = [FieldStore.open(f"{args.fields}/{e}_small") for e in envs]
        train = torch.cat([torch.from_numpy(s.load("train")) for s in stores])
        mean = mean_field(train)
        flat = train.float().flatten(1)
        centre = flat.mean(0)
        _, _, v = torch.pca_lowrank(flat - centre, q=PCA_COMPONENTS + 32, center=False, niter=4)
        basis = v[:, :PCA_COMPONENTS]
        del flat
        pca = lambda x: (((x.flatten(1) - centre) @ basis) @ basis.T + centre).reshape(x.shape)
        vals = {e: torch.from_numpy(s.load("val")) for e, s in zip(envs, stores)}
        vals["all"] = torch.cat(list(vals.values()))
        for split, frames in vals.items():
            row = {"frames": len(frames), "shipped": relative_error(now, frames), "before": relative_error(before, frames),
                   f"pca{PCA_COMPONENTS}": relative_error(pca, frames),
                   "mean_field": relative_error(lambda x: (mean * now.mask).expand_as(x), frames)}
            out[f"{family}/{split}"] = row
            print(family, split, {k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()}, flush=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
