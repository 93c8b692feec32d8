"""Replay data: multi-step rows for the SD3 targets and FEDG routing of transitions."""

from .fedg import CurriculumReward, FEDGRouter, MixedReplaySampler, next_levels, relabel_rewards, RewardMerge
from .multistep import next_level_key, NStepTransitionBuilder, TRANSITION_VALID_KEY

__all__ = [
    "CurriculumReward",
    "FEDGRouter",
    "MixedReplaySampler",
    "NStepTransitionBuilder",
    "RewardMerge",
    "TRANSITION_VALID_KEY",
    "next_level_key",
    "next_levels",
    "relabel_rewards",
]
