# Baseline fluid features that need no training: fluid_velocity average-pooled to grid^dim blocks,
# flattened (m/s x scale), via fsc_torchrl.features.make_features(kind="pooled", ...).
kind: pooled
grid: 4              # blocks per axis (or one entry per axis, e.g. [4, 4])
scale: 0.1           # as the state's velocities (0.1 x m/s)
concat: true
drop_field: false
