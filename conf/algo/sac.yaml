# SAC (Haarnoja et al. 2018) through torchrl.objectives.SACLoss: TanhNormal actor, twin critics,
# learned temperature. Exploration comes from the stochastic policy (the exploration group is unused).
name: sac
family: stochastic
policy_delay: 1
alpha_init: 1.0
fixed_alpha: false
target_entropy: auto      # -action_dim
loss_function: l2
lr_alpha: 3.0e-4
num_steps: 1
