# Transport in 3D (paper 5.4): one spout carries the ball to the centres of 3 x 2 x 2 cells,
# a new cell when one is reached or every reach_steps steps (Eq. 7).
# Options: fsc_torchrl.envs.transport.TransportConfig (choices and their reasons in its module docstring).
task: transport
variant: "3d"
quality: small            # small: 40x24x16 grid (dx 0.04 m; CPU training, tests); paper: 80x48x32 (dx 0.02 m)
shape: ball               # ball | cube | cross | octahedron (each with the ball's volume)
spawn_jitter: 0.02        # m, uniform in x and z
position_sharpness: 30.0  # k_p (1/m^2): exp(-k_p |p* - p|^2)
velocity_sharpness: 1.0   # k_v (s^2/m^2): exp(-k_v |v|^2)
accel_scales: [1600.0, 400.0, 2000.0]  # a0 -> x (m/s^2), a1 -> z (m/s^2), a2 -> nozzle angle (rad/s^2)
max_rates: [20.0, 5.0, 25.0]           # |vx|, |vz| (m/s), |omega| (rad/s)
spout_z_range: [0.14, 0.50]  # m
angle_range: [1.0, 2.2]      # rad; nozzle direction (cos a, sin a, 0), pi/2 straight up
initial_outflux: 0.0      # alpha = (a3 + 1) / 2 at reset
ball_density: 4.0         # kg/m^3 (fluid: 1.0)
rigid_coupling: shared    # shared | two_phase (3D draft within 4.4% at paper quality, shared 10.8%; its jet does not hold the ball at small)
n_bodies: 1
max_steps: 1000           # control steps of 4 ms
spawn: [[0.75, 0.75, 0.32]]   # m, ball centre at reset
spout_starts: [[0.85, 0.08, 0.32]]  # m, the spout at reset
bounds: [[0.5, 0.25, 0.12], [1.2, 0.85, 0.52]]  # m: the ball leaving this box ends the episode
spout_x_range: [0.45, 1.25]  # m
target_x_range: [0.65, 1.05] # m, x* (X axis)
target_height: 0.55       # m, y* (X axis)
target_depth: 0.32        # m, z* (X axis)
min_target_shift: 0.15    # m, a new x* at least this far from the previous one
cell_box: [[0.6, 0.4, 0.2], [1.1, 0.76, 0.44]]  # m, split into cells (3D)
cells: [3, 2, 2]          # along x, y, z
reach_radius: 0.04        # m: |x - x*| (X axis) or |p - p*| (3D) under this reaches the target
reach_steps: 250          # control steps allowed per target (1 s)
on_timeout: redraw      # a target not reached in time: terminate the episode | redraw it
weights: [0.25, 0.15]     # w1 position, w2 velocity
miss_penalty: 0.1         # w3 per step while |x* - x| > block_size[0] (X axis only)
bound_penalty: 2.5        # when the ball leaves bounds
block_size: [0.1, 0.1]    # m, (d_x, d_z) of Omega's blocks (X axis; 3D uses the cells')
subgoal_reward: 0.4       # r_Omega inside Omega
