"""Losses: SD3 (softmax double-Q with twin actors) and the paper's multi-step SD3."""

from .multistep_sd3 import TwoStepSD3Loss
from .sd3 import SD3Loss, TwinActorPolicy

__all__ = ["SD3Loss", "TwoStepSD3Loss", "TwinActorPolicy"]
