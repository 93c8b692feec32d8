# PPO (Schulman et al. 2017) through torchrl.objectives.ClipPPOLoss + GAE: on-policy, each
# collector batch is used for `epochs` passes and then dropped (no replay of old data).
# Learns Pendulum-v1 at experiment=cpu/pendulum_on_policy (102k frames, seed 0): -150.3 against random -1134
# (docs/results/pendulum_on_policy/).
name: ppo
advantage: gae            # gae | td_lambda (algo=ppo_tdlambda)
family: on_policy
clip_epsilon: 0.2
gae_lambda: 0.95
epochs: 10                # passes over each collector batch
minibatch_size: 64
entropy_coeff: 0.0
critic_coeff: 0.5
loss_critic_type: l2
normalize_advantage: true
max_grad_norm: 0.5
