# Ornstein-Uhlenbeck (red) action noise through torchrl.modules.OrnsteinUhlenbeckProcessModule,
# restarted per episode (InitTracker's is_init).
kind: ou
sigma: 0.2                # OU sigma as a fraction of the action half-range (DDPG: 0.2)
theta: 0.15               # mean reversion rate (DDPG)
dt: 0.01                  # integration step of the process (DDPG)
