# CSV scalars under <run_dir>/logs/scalars/<name>.csv (torchrl.record.loggers.CSVLogger).
# recipes/report.py and the learning-curve plot read these files (written with every logger).
backend: csv
