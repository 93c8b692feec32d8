# TensorBoard through torchrl.record.loggers.TensorboardLogger (<run_dir>/tensorboard; needs the
# tensorboard package). CSV files are written too.
backend: tensorboard
media: true               # at the end: learning curve (image), final evaluation (table as text); no video
video_width: 192
video_every: 2
fps: 25
