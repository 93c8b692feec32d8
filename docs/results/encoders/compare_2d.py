"""Held-out relative error of the shipped 2D encoders of one quality (or of one candidate
checkpoint) per validation split, against the encoders shipped before (read from git), PCA fitted
on the same training frames (128 components: the encoders' latent size; --pca adds others), and
the mean field. Needs the field stores of recipes/collect_fields.py (outputs/fields/).

    python docs/results/encoders/compare_2d.py --before 475a560 --out docs/results/encoders/small_2d_2026-12-23.json
    python docs/results/encoders/compare_2d.py --quality paper --families scoop --pca 128 256 --before 1c67f41 --out docs/results/encoders/paper_2d_2026-12-24.json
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
    p.add_argument("--quality", default="small", choices=["small", "paper"])
    p.add_argument("--families", nargs="+", default=list(FAMILIES), choices=list(FAMILIES))
    p.add_argument("--encoder", default=None, help="checkpoint to compare (one family); default: the shipped file")
    p.add_argument("--pca", nargs="+", type=int, default=[128], help="PCA sizes (128: the encoders' latent size)")
    p.add_argument("--fields", default="outputs/fields")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    if args.encoder and len(args.families) != 1:
        raise SystemExit(f"--encoder compares one family's checkpoint: name one of --families, got {args.families}")
    torch.set_num_threads(1)
    out = {}
    for family in args.families:
        envs, name = FAMILIES[family], f"{family}_{args.quality}.pt"
        now, before = load_autoencoder(args.encoder or PACKAGE_DIR / name), _encoder_at(args.before, name)
        stores = [FieldStore.open(f"{args.fields}/{e}_{args.quality}") for e in envs]
        train = torch.cat([torch.from_numpy(s.load("train")) for s in stores])
        mean = mean_field(train)
        flat = train.float().flatten(1)
        centre = flat.mean(0)
        _, _, v = torch.pca_lowrank(flat - centre, q=max(args.pca) + 32, center=False, niter=4)
        del flat
        pcas = {k: (lambda x, b=v[:, :k]: (((x.flatten(1) - centre) @ b) @ b.T + centre).reshape(x.shape))
                for k in args.pca}
        vals = {e: torch.from_numpy(s.load("val")) for e, s in zip(envs, stores)}
        vals["all"] = torch.cat(list(vals.values()))
        for split, frames in vals.items():
            row = {"frames": len(frames), "shipped": relative_error(now, frames), "before": relative_error(before, frames),
                   **{f"pca{k}": relative_error(pca, frames) for k, pca in pcas.items()},
                   "mean_field": relative_error(lambda x: (mean * now.mask).expand_as(x), frames)}
            out[f"{family}/{split}"] = row
            print(family, split, {k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()}, flush=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
