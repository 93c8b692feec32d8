# Weights & Biases through torchrl.record.loggers.WandbLogger; offline unless mode=online. CSV
# files are written too. An offline run syncs to a server unchanged, media included:
#   wandb sync <run_dir>/wandb/offline-run-*
backend: wandb
mode: offline             # offline | online (online needs a reachable server and a login)
project: fsc_torchrl
entity: null
media: true               # at the end: learning curve (image), final evaluation (table), rollout (video)
video_width: 192          # px, the rollout of the final policy (fluid envs only)
video_every: 2            # keep one frame every this many control steps
fps: 25
