# Scoop balls (paper 5.2): a spoon scoops 5 floating rigid balls; reward paper Eq. 5.
# Options: fsc_torchrl.envs.scoop.ScoopConfig.
task: scoop
quality: small            # small: 64^2 grid (CPU training, tests); paper: 128^2 as in the paper
resolution: null          # simulation resolution factor (1 = 64^2 grid); null: the quality's. The field stays on the quality's grid (Fig. 9 transfer)
target_balls: false
max_steps: 150            # control steps of 8 ms
rigid_coupling: shared        # shared | two_phase: ball-fluid coupling (fsc_torchrl.sim.solver docstring)
goal: [0.4, 0.8]          # target spoon centre x* (m)
weights: [2.0, 0.25, 0.25]  # w1 position, w2 velocity, w3 angle
min_balls_for_rest: 2     # gate I(#in >= 2) of the velocity and angle terms
rigid_balls: true         # false: soft elastic balls (the authors' code)
ball_density: 1.8         # kg/m^2 (fluid: 3.2)
slab_speed: 2.0           # m/s: each fluid slab starts at U[-slab_speed, slab_speed] (0: fluid at rest)
