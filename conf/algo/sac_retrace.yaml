# SAC with Retrace(lambda) critic targets (Munos et al. 2016; the paper's "SAC-Retrace(lambda)"
# baseline): fsc_torchrl.objectives.SACRetraceLoss over replay rows of num_steps consecutive
# transitions, each carrying the behaviour policy's log-probability of its action; importance
# weights c = lambda min(truncation, pi / mu). Exploration comes from the stochastic policy.
# Learns Pendulum-v1 at experiment=cpu/pendulum (4000 frames, seed 0): -125.3 +- 78.1 (5 episodes)
# against random about -1100 (docs/results/pendulum_on_policy/README.md).
name: sac_retrace
family: stochastic
policy_delay: 1
alpha_init: 1.0
fixed_alpha: false
target_entropy: auto      # -action_dim
loss_function: l2
lr_alpha: 3.0e-4
num_steps: 4              # transitions per replay row (the Retrace sequence)
retrace_lambda: 1.0       # trace decay (Retrace's 1: the truncated ratio alone cuts the trace)
truncation: 1.0           # upper bound of the importance ratio pi / mu
