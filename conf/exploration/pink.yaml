# Pink (1/f) action noise (Eberhard et al. 2023; the paper's default), one sequence per env and
# episode (fsc_torchrl.modules.PinkNoiseModule).
kind: pink
sigma: 0.1                # std as a fraction of the action half-range (authors: 0.1 on [-1, 1])
beta: 1.0                 # PSD exponent: 0 white, 1 pink, 2 red
