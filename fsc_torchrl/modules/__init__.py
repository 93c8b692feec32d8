"""Policy-side modules: pink-noise exploration, the FEDG guide-bit policy and the actors' ScaledTanh output."""

from .fedg import AppendGuideBit, FEDGGuideSelector, GUIDE_ACTIVE_KEY, GUIDE_BIT_KEY, SUBGOAL_REWARD_KEY, subgoal_reached
from .pink_noise import PinkNoiseModule, powerlaw_noise
from .scaled_tanh import ScaledTanh

__all__ = [
    "AppendGuideBit",
    "FEDGGuideSelector",
    "GUIDE_ACTIVE_KEY",
    "GUIDE_BIT_KEY",
    "PinkNoiseModule",
    "ScaledTanh",
    "SUBGOAL_REWARD_KEY",
    "powerlaw_noise",
    "subgoal_reached",
]
