# Does the autoencoder's latent help the learner? (issue 14 item 5): the paper's method on
# squeeze_double_walls with the fluid feature from the pretrained encoder of the family
# (features=encoder, 128 latents), from the velocity field average-pooled to 4x4 blocks
# (features=pooled, 32 numbers: the cpu presets' default) and without a fluid feature
# (features=none), at the cpu preset (experiment=cpu/squeeze_double_walls: 40k frames, where the
# cpu_500k runs are still learning), three seeds; see docs/results/fluid_features/README.md.
#   python recipes/reproduce.py results=fluid_features
#   python recipes/reproduce.py results=fluid_features 'only=[squeeze_double_walls:encoder:1]'
name: fluid_features
describes: "encoder against pooled fluid features (issue 14 item 5)"
groups:
  - tasks: [squeeze_double_walls]
    methods:
      encoder: [algo=two_step_sd3, features=encoder]
      pooled: [algo=two_step_sd3, features=pooled]
      none: [algo=two_step_sd3, features=none]
    seeds: [0, 1, 2]
metrics: [eval/return, eval/metrics/balls_in_net]
budgets:
  cpu:
    experiment: cpu
    seeds: [0, 1, 2]
    episodes: 32
    root: outputs/fluid_features
    kept: docs/results/fluid_features/runs
    reports: docs/results/fluid_features
    hours: 1.0
