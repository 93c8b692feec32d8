# Gaussian white action noise through torchrl.modules.AdditiveGaussianModule (constant sigma).
kind: white
sigma: 0.1                # std as a fraction of the action half-range
