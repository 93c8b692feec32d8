# Reward-merge baseline (paper Fig. 13): no guide policy, one replay buffer; updates train on
# r + subgoal_weight * r_Omega.
enabled: false
baseline: reward_merge
subgoal_weight: 1.0       # the plain sum
