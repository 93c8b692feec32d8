# PPO with TD(lambda) (paper 5.2's "PPO-TD(lambda)", van Seijen and Sutton 2014): ClipPPOLoss whose
# advantages and critic targets come from TorchRL's TDLambdaEstimator (lambda-returns G^lambda;
# advantage G^lambda - V(s)) instead of GAE. At equal lambda the two are the same numbers
# (sum_k (gamma lambda)^k delta_{t+k} = G^lambda_t - V(s_t); tests/test_training.py checks it on
# a batch), so the variant differs from algo=ppo through td_lambda alone.
# Learns Pendulum-v1 at experiment=cpu/pendulum_on_policy (102k frames, seed 0): -150.8 against random -1134
# (docs/results/pendulum_on_policy/).
name: ppo_tdlambda
family: on_policy
advantage: td_lambda
td_lambda: 0.8            # lambda of the lambda-returns (the paper gives none; ppo's GAE uses 0.95)
clip_epsilon: 0.2
epochs: 10                # passes over each collector batch
minibatch_size: 64
entropy_coeff: 0.0
critic_coeff: 0.5
loss_critic_type: l2
normalize_advantage: true
max_grad_norm: 0.5
