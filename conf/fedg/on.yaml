# FEDG (paper §4, Algorithm 1): a guide policy for the sub-goal reward r_Omega (the env's
# subgoal_reward) shares the networks through a guide bit; where r_Omega(s) = 0 it acts with
# probability guide_prob; transitions go to D (task) and D_Omega (guide); batches mix both.
enabled: true
guide_prob: 0.3           # the paper's guiding probability
num_bits: 1               # copies of the guide bit appended to the state (authors: 2)
ratio: [1.0, 1.0]         # D : D_Omega rows of one optim.batch_size batch (batch_per_buffer=false)
batch_per_buffer: false   # true: optim.batch_size rows from EACH of D and D_Omega per update, as the
                          # authors' code (256 + 256; ratio unused); false: one batch split by ratio
subgoal_atol: null        # r_Omega(s) counts as reached where |r_Omega(s)| > subgoal_atol; null: the task's
                          # own (0, but n (w1 + w2) for music, whose guide reward is dense outside Omega)
subgoal_terminates: false # true: the guide's episode ends in Omega (see FEDGRouter)
