# Curriculum learning baseline (paper Fig. 13): no guide policy, one replay buffer; updates train
# on the sub-goal reward r_Omega for the first switch_fraction of the run's frames, on the task
# reward afterwards (a function of the frame counter, so a resumed run switches at the same frame).
enabled: false
baseline: curriculum
switch_fraction: 0.25     # the paper's 25%
