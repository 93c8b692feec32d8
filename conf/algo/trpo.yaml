# TRPO (Schulman et al. 2015) through fsc_torchrl.objectives.TRPOLoss + GAE: on-policy; each
# collector batch gets one natural-gradient step of the actor (conjugate gradient on
# Fisher-vector products, scaled to the KL radius max_kl, backtracking line search) and
# critic_epochs passes of critic steps, and is then dropped.
# Learns Pendulum-v1 at experiment=cpu/pendulum_on_policy (102k frames, seed 0): -152.2 against random -1134
# (docs/results/pendulum_on_policy/).
name: trpo
family: on_policy
max_kl: 0.01              # trust region: mean KL(old || new) per policy step
cg_iters: 10              # conjugate-gradient iterations (Fisher-vector products)
cg_damping: 0.1           # F + damping I
backtrack_coeff: 0.8      # line search: step fractions 1, 0.8, 0.64, ...
max_backtracks: 10
gae_lambda: 0.95
critic_epochs: 5          # passes of critic steps over each collector batch
minibatch_size: 64        # critic minibatch
critic_coeff: 1.0
loss_critic_type: l2
normalize_advantage: true
max_grad_norm: 0.5        # critic gradient clipping
