# Balance cube (paper 5.3, Fig. 11): the balance task with a cube of the ball's volume.
# Options: fsc_torchrl.envs.balance.BalanceConfig.
task: balance
quality: small            # small: 40x24x16 grid (dx 0.04 m; CPU training, tests); paper: 80x48x32 (dx 0.02 m)
shape: cube              # ball | cube | cross | octahedron (each with the ball's volume)
n_bodies: 1
max_steps: 1000           # control steps of 4 ms
spawn: [[0.75, 0.75, 0.32], [0.95, 0.73, 0.32]]    # m, body centres at reset (the first n_bodies)
spawn_jitter: 0.02        # m, uniform in x and z
targets: [[0.75, 0.55, 0.32], [0.95, 0.55, 0.32]]  # m, p* per body
weights: [0.25, 0.15, 2.5]  # w1 position, w2 velocity, w3 bound penalty (paper Eq. 6, per body)
position_sharpness: 30.0  # k_p (1/m^2): exp(-k_p |p* - p|^2)
velocity_sharpness: 1.0   # k_v (s^2/m^2): exp(-k_v |v|^2)
bounds: [[0.6, 0.25, 0.12], [1.1, 0.85, 0.52]]     # m: a body centre leaving this box ends the episode
subgoal_radius: 0.05      # m, Omega: spout within this horizontal distance of the body
subgoal_reward: 0.4       # r_Omega inside Omega
accel_scales: [1600.0, 400.0, 2000.0]  # a0 -> x (m/s^2), a1 -> z (m/s^2), a2 -> nozzle angle (rad/s^2)
max_rates: [20.0, 5.0, 25.0]           # |vx|, |vz| (m/s), |omega| (rad/s)
spout_x_range: [0.55, 1.15]  # m
spout_z_range: [0.14, 0.50]  # m
angle_range: [1.0, 2.2]      # rad; nozzle direction (cos a, sin a, 0), pi/2 straight up
initial_outflux: 0.0      # alpha = (a3 + 1) / 2 at reset
ball_density: 4.0         # kg/m^3 (fluid: 1.0)
rigid_coupling: shared    # shared | two_phase (3D draft within 4.4% at paper quality, shared 10.8%; its jet does not hold the ball at small)
