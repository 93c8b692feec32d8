# The default: the algorithm's own choice, resolved when the config is composed. Deterministic
# actors (td3, sd3, two_step_sd3, n_step_sd3, 2sd3) get `pink` (pink.yaml's entries, overridable as
# exploration.sigma=...); sac and ppo explore by sampling their stochastic policy (`policy`).
# Naming a noise (exploration=pink) for sac or ppo is an error: they would ignore it.
defaults:
  - pink
  - _self_
kind: auto
