# TensorBoard event files under <run_dir>/tensorboard (torchrl.record.loggers.TensorboardLogger;
# needs `pip install tensorboard`). CSV files are written too.
backend: tensorboard
