# TD3 (Fujimoto et al. 2018) through torchrl.objectives.TD3Loss: clipped double-Q target,
# delayed actor and target updates.
name: td3
family: deterministic     # deterministic actor + additive exploration noise
policy_delay: 2           # actor (and target) update every 2 critic updates
policy_noise: 0.2         # target policy smoothing noise (std, action units)
noise_clip: 0.5
pretanh_penalty: 0.1       # λ of the actor's pre-tanh penalty λ·mean|Q|·mean(max(|u| - limit, 0)²) (0: off)
pretanh_limit: 2.6467      # atanh(0.99): actions up to 99% of the range are free (fsc_torchrl.objectives.action_penalty)
bc_weight: 0.0             # λ of behaviour cloning on demonstration rows, λ·mean|Q|·d·f·mean_a (π(s) - a)² (0: off;
                           # > 0 needs collector.init_policy=heuristic; fsc_torchrl.objectives.behaviour_cloning)
bc_q_filter: true          # f = [Q(s, a) > Q(s, π(s))]: clone a demonstration only where the critic rates it higher
loss_function: l2         # MSE(Q1, y) + MSE(Q2, y), as the reference
num_steps: 1              # levels per replay row (1: plain transitions)
