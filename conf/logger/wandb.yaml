# Weights & Biases through torchrl.record.loggers.WandbLogger; offline unless mode=online
# (sync later with `wandb sync <run_dir>/wandb/offline-run-*`). CSV files are written too.
backend: wandb
mode: offline             # offline | online (online needs a reachable server and a login)
project: fsc_torchrl
entity: null
