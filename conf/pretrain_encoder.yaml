# Train the fluid-velocity autoencoder of a task family on collected fields
# (recipes/collect_fields.py) and save the best checkpoint by validation error.
#   python recipes/pretrain_encoder.py env=scoop_balls env.quality=small data_envs=[scoop_balls,scoop_target_balls]
defaults:
  - env: scoop_balls   # names the task family and the quality (env.quality) of the encoder
  - override hydra/job_logging: stdout
  - _self_

data_envs: null          # envs whose collected fields to train on (same family); null: just env
data_root: outputs/fields   # stores are <data_root>/<env>_<quality> (collect_fields' out_dir)
max_train_frames: null   # cap per env (memory); null: all
max_val_frames: null

model:                   # fsc_torchrl.features.AutoencoderConfig
  latent_dim: null       # null: 128 for 2D fields, 64 for 3D
  channels: null         # conv widths per resolution level (last repeats); null: 2D [32, 64, 64], 3D [16, 32, 32, 32]
  min_size: null         # halve axes until they are at most this many cells; null: 2D 8, 3D 4
  negative_slope: 0.1
  batch_norm: true

train:                   # fsc_torchrl.features.training.TrainSettings
  steps: 2500
  batch_size: 64
  lr: 1.0e-3
  lr_schedule: cosine    # cosine | constant
  eval_every: 500
  seed: 0
  checkpoint_every: 100  # steps between writes of <out_dir>/train_state.pt (resume=true continues from it)

device: cpu              # cpu | cuda | auto (cuda if available)
threads: null            # torch CPU threads; null: torch's default

logger:
  backend: csv           # csv (torchrl CSVLogger) | wandb (offline run) | none
  project: fsc_torchrl   # wandb project
  offline: true          # wandb: no network

resume: false            # true: continue the unfinished run in out_dir (its train_state.pt)
out_dir: null            # best.pt, summary.json, logs/; null: outputs/encoders/<family>_<quality>
install: null            # null | cache (~/.cache/fsc_torchrl/encoders) | package (shipped: fsc_torchrl/features/pretrained)
progress: true

hydra:
  run:
    dir: .   # Hydra creates this folder even with no output_subdir; every output goes to its own option
  output_subdir: null
  job:
    chdir: false
