"""Policy-side modules: pink-noise exploration and the FEDG guide-bit policy."""

from .fedg import AppendGuideBit, FEDGGuideSelector, GUIDE_ACTIVE_KEY, GUIDE_BIT_KEY, SUBGOAL_REWARD_KEY, subgoal_reached
from .pink_noise import PinkNoiseModule, powerlaw_noise

__all__ = [
    "AppendGuideBit",
    "FEDGGuideSelector",
    "GUIDE_ACTIVE_KEY",
    "GUIDE_BIT_KEY",
    "PinkNoiseModule",
    "SUBGOAL_REWARD_KEY",
    "powerlaw_noise",
    "subgoal_reached",
]
