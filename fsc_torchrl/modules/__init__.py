"""Policy-side modules: pink-noise exploration, the FEDG guide-bit policy, the actors' ScaledTanh
output and the networks' observation normaliser."""

from .fedg import AppendGuideBit, FEDGGuideSelector, subgoal_reached
from .observation_norm import ObservationNormalizer, fit_observation_norm
from .pink_noise import PinkNoiseModule, powerlaw_noise
from .scaled_tanh import ScaledTanh

__all__ = [
    "AppendGuideBit",
    "FEDGGuideSelector",
    "ObservationNormalizer",
    "PinkNoiseModule",
    "ScaledTanh",
    "fit_observation_norm",
    "powerlaw_noise",
    "subgoal_reached",
]
