# Squeeze with double walls (paper 5.1): two side walls squeeze the tank so that 5 floating balls
# get over the posts of a net at the centre bottom and drop in; reward = balls in the net per step.
# Options: fsc_torchrl.envs.squeeze.SqueezeConfig (the module docstring documents every choice).
task: squeeze
quality: small                # small: 64^2 grid (CPU training, tests); paper: 128^2
resolution: null          # simulation resolution factor (1 = 64^2 grid); null: the quality's. The field stays on the quality's grid (Fig. 9 transfer)
single_wall: false
target_balls: false
n_balls: 5
max_steps: 300                # control steps of 8 ms; the time limit is a truncation
rigid_coupling: shared        # shared | two_phase: ball-fluid coupling (fsc_torchrl.sim.solver docstring)
accel_scale: 30.0             # m/s^2 of wall acceleration per unit action (+x positive for both walls)
max_speed: 1.5                # wall speed clamp (m/s)
left_wall_limits: [0.06, 0.34]   # x range of the left wall (m); starts at the lower limit
right_wall_limits: [0.66, 0.94]  # x range of the right wall (m); starts at the upper limit
fluid_depth: 0.16             # fluid depth with the walls open (m; floor at y = 0.047)
net_center: 0.5               # x of the net centre (m)
net_width: 0.24               # interior width between the posts (m): 5 balls side by side
net_height: 0.28              # y of the posts' top (m): above the floating balls at rest
net_thickness: 0.012          # posts and bottom plate (m)
ball_radius: 0.022            # m
ball_density: 1.2             # kg/m^2 (fluid 3.2: balls float, overlapping pairs too)
observe_in_net: false         # true: append the latched in-net flags to the observation
