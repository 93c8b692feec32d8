# The default: the env's own choice, resolved when the config is composed. A fluid task gets
# `pooled` (the entries below, which can be overridden as features.grid=... etc.), an env without
# a fluid field (pendulum) gets `none`. Naming a kind (features=pooled) on such an env is an error.
kind: auto
grid: 4              # blocks per axis (or one entry per axis, e.g. [4, 4])
scale: 0.1           # as the state's velocities (0.1 x m/s)
concat: true
drop_field: false
