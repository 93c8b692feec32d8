# The paper's method: SD3 with the two-step max Bellman target
# y = r + γ max(V(s'), r' + γ V(s'')) (fsc_torchrl.objectives.TwoStepSD3Loss).
name: two_step_sd3
family: deterministic
policy_delay: 1
beta: 10.0
policy_noise: 0.2
noise_clip: 0.5
pretanh_penalty: 0.1       # λ of the actor's pre-tanh penalty λ·mean|Q|·mean(max(|u| - limit, 0)²) (0: off)
pretanh_limit: 2.6467      # atanh(0.99): actions up to 99% of the range are free (fsc_torchrl.objectives.action_penalty)
bc_weight: 0.0             # λ of behaviour cloning on demonstration rows, λ·mean|Q|·d·f·mean_a (π(s) - a)² (0: off;
                           # > 0 needs collector.init_policy=heuristic; fsc_torchrl.objectives.behaviour_cloning)
bc_q_filter: true          # f = [Q(s, a) > Q(s, π(s))]: clone a demonstration only where the critic rates it higher
importance_sampling: false
loss_function: l2
num_steps: 2              # rows (s, a, s', a', s'') from NStepTransitionBuilder(2)
operator: max             # max over the 1..n-step targets
