# The default: the env's own choice, resolved when the config is composed. A fluid task gets
# `pooled` (pooled.yaml's entries, which can be overridden as features.grid=... etc.), an env
# without a fluid field (pendulum) gets `none`. Naming a kind (features=pooled) on such an env is
# an error.
defaults:
  - pooled
  - _self_
kind: auto
