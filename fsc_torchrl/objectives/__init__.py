"""Losses: SD3 (softmax double-Q with twin actors), the paper's multi-step SD3, TorchRL's TD3,
SAC and clipped PPO with the lean MLP forward pass (:mod:`.stacked_mlp`), TRPO and SAC with
Retrace(lambda) targets (which TorchRL lacks), a fused soft target update, and behaviour cloning
on demonstration rows for the deterministic actors (:mod:`.behaviour_cloning`)."""

from .multistep_sd3 import TwoStepSD3Loss
from .ppo import FastClipPPOLoss
from .retrace import SACRetraceLoss, retrace_targets
from .sac import FastSACLoss
from .sd3 import SD3Loss
from .soft_update import ForeachSoftUpdate
from .stacked_mlp import StackedMLP
from .td3 import FastTD3Loss
from .trpo import TRPOLoss, conjugate_gradient
from .behaviour_cloning import DEMONSTRATION_KEY
from .twins import TwinActorPolicy

__all__ = ["DEMONSTRATION_KEY", "FastClipPPOLoss", "FastSACLoss", "FastTD3Loss", "ForeachSoftUpdate", "SACRetraceLoss", "SD3Loss", "StackedMLP",
           "TRPOLoss", "TwinActorPolicy", "TwoStepSD3Loss", "conjugate_gradient", "retrace_targets"]
