"""The twins of SD3 (Pan et al. 2020): two actors and two critics paired one to one, their
parameters stacked in the loss, and the rule that acts with them."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

#: SD3 is defined with two actors and two critics, paired one to one
NUM_TWINS = 2


def share_twin_storage(module: nn.Module, stacked: TensorDictBase, index: int) -> None:
    """Make the parameters and buffers of ``module`` views of copy ``index`` of ``stacked``.

    Parameters
    ----------
    module
        The module whose parameters were stacked (``TensorDict.from_modules``).
    stacked
        The stacked parameters (leaves ``[N, ...]``, keys as ``TensorDict.from_module(module)``).
    index
        Which copy ``module`` becomes.

    After it, in-place updates of ``stacked`` (optimiser steps, ``load_state_dict``) are seen by
    ``module``; ``module``'s parameters are new leaves (gradients never reach them).
    """
    for key, value in stacked.items(True, True):
        *path, name = key
        owner = module.get_submodule(".".join(path))
        view = value.data[index]
        if name in owner._parameters:
            setattr(owner, name, nn.Parameter(view, requires_grad=owner._parameters[name].requires_grad))
        else:
            owner._buffers[name] = view


class TwinActorPolicy(TensorDictModuleBase):
    """SD3's acting rule: both actors propose an action, the one its own critic values more is
    taken (Pan et al. 2020; authors' ``select_action``). Reads the loss's *current* parameters,
    so it always acts with the trained actors. Add exploration noise after it
    (e.g. ``TensorDictSequential(TwinActorPolicy(loss), PinkNoiseModule(...))``).
    """

    def __init__(self, loss) -> None:  # an SD3Loss (or a subclass)
        super().__init__()
        self.loss = loss
        self.action_key = loss.tensor_keys.action
        self.in_keys = loss._state_keys
        self.out_keys = [self.action_key]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        with torch.no_grad():
            actions, q = self.loss._actions_and_own_q(tensordict, detach_critic=False)
            best = q.argmax(0)  # [*B]
            index = best.reshape(1, *best.shape, *([1] * (actions.ndim - best.ndim - 1)))
            action = actions.gather(0, index.expand(1, *actions.shape[1:])).squeeze(0)
        tensordict.set(self.action_key, action)
        return tensordict
