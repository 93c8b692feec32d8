# The default: the algorithm's own choice, resolved when the config is composed. Deterministic
# actors (td3, sd3, two_step_sd3, n_step_sd3, 2sd3) get `pink` (the entries below, overridable as
# exploration.sigma=...); sac and ppo explore by sampling their stochastic policy (`policy`).
# Naming a noise (exploration=pink) for sac or ppo is an error: they would ignore it.
kind: auto
sigma: 0.1                # std as a fraction of the action half-range (authors: 0.1 on [-1, 1])
beta: 1.0                 # PSD exponent: 0 white, 1 pink, 2 red
