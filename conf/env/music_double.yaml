# Music player, double ball (paper 5.5): two spouts, two balls, each ball its own voice
# (variable tempo); rewards summed.
# Options: fsc_torchrl.envs.music.MusicConfig (choices and their reasons in its module docstring).
task: music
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
n_bodies: 2
max_steps: 1500           # control steps of 4 ms (6 s)
spawn: [[0.65, 0.6, 0.32], [1.05, 0.6, 0.32]]   # m, ball centres at reset
spout_starts: [[0.65, 0.08, 0.32], [1.05, 0.08, 0.32]]  # m, one spout per ball
bounds: [[0.4, 0.25, 0.12], [1.3, 0.9, 0.52]]  # m: a ball leaving this box ends the episode
spout_x_range: [0.4, 1.3]    # m
keyboard_x_range: [0.45, 1.25]  # m, seven keys C D E F G A B side by side
key_plane: 0.8            # m, the keys' lower face
contact_tolerance: 0.015  # m, a ball top this close to the key plane touches the keys
script: random            # random | a shipped script (scale, twinkle, two_voices) | a script file
first_note: 150           # random scripts: steps before the first note's earliest time
note_interval: [75, 200]      # random scripts: steps between a ball's notes
hit_window: 50            # steps: a hit this close to its note plays it; later, the note is missed
hit_weights: [5.0, 0.05, 1.0, 0.005]  # mu1, mu2 (per step of timing error), mu3 (per key), mu4 (per step without a hit)
bound_penalty: 10.0       # when a ball leaves bounds
guide_window: 60          # steps: Omega's |t - t*| < delta t
guide_height: 0.55        # m, the guide reward's p*: under the target key at this height
guide_weights: [0.25, 0.15, 1.0]  # w1 position, w2 velocity, w3 inside Omega (per ball; w3 > n (w1 + w2))
