"""Every TensorDict key the layers exchange, defined once.

The envs write them, the feature transforms, FEDG modules, replay code and trainer read them;
each layer imports its keys from here (this module imports nothing), so a renamed key is one
edit. Keys that TorchRL's own transforms and losses write (``reward``, ``done``, ``is_init``,
``episode_reward``, ``step_count``, ``state_action_value``) keep TorchRL's names; the ones we read
are named here too, so that no layer spells them out. A loss's own keys are its
``tensor_keys`` (``loss.set_keys(...)``), never these constants.
"""

import torch

# -- written by the envs (fsc_torchrl.envs.FluidSolidEnv), each [num_envs, ...] -------------------
#: the task's state vector (driver state d, solid state q, task flags), float32 [obs_dim]
OBSERVATION = "observation"
#: the fluid velocity field [dim, *grid] (channels first, axes x, y(, z)), for the feature encoder
FLUID_VELOCITY = "fluid_velocity"
#: r_Omega(s) of the task's sub-goal region (FEDG) at the state; ("next", ...) holds r_Omega(s')
SUBGOAL_REWARD = "subgoal_reward"
#: the per-step task metrics, one float32 [1] entry per name
METRICS = "metrics"
#: the metric every env reports: 1 where the simulation blew up (the env then terminates)
UNSTABLE = "unstable"

# -- written by the fluid-feature transforms (fsc_torchrl.features) --------------------------------
#: the encoded (or pooled) field, appended to OBSERVATION when the transform concatenates
FLUID_FEATURES = "fluid_features"

# -- written by the FEDG modules (fsc_torchrl.modules.fedg, fsc_torchrl.data.fedg) -----------------
#: the guide bit fed to actor and critic (0: task policy pi, 1: guide pi_Omega)
GUIDE_BIT = "guide_bit"
#: which policy acted during collection (bool), kept for statistics
GUIDE_ACTIVE = "guide_active"
#: OBSERVATION with the guide bit appended (the FEDG networks' input)
FEDG_OBSERVATION = "fedg_observation"

# -- written by the training envs' transforms (fsc_torchrl.training) -------------------------------
#: the simulator's seconds of a step (StepTimer): the run's sim_s
SIM_SECONDS = "sim_seconds"
#: TorchRL's InitTracker: the first step of an episode (restarts the per-episode noise)
IS_INIT = "is_init"
#: TorchRL's RewardSum: the return so far of the episode
EPISODE_REWARD = "episode_reward"
#: TorchRL's StepCounter: steps so far of the episode
STEP_COUNT = "step_count"


def subgoal_reached(subgoal_reward: torch.Tensor, atol: float = 0.0) -> torch.Tensor:
    """What a SUBGOAL_REWARD value means: ``r_Omega(s) != 0`` (``|r_Omega(s)| > atol``) is a state
    inside the sub-goal region Omega (FEDG's collection rule and its D / D_Omega routing)."""
    return subgoal_reward.abs() > atol
