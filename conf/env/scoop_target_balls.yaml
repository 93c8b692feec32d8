# Scoop target balls (paper 5.2): 2 good and 6 bad balls (redrawn every reset); f = (w+ #in+ - w- #in-) exp(-|.|^2).
# Success: both good balls and no bad ball in the spoon. Options: fsc_torchrl.envs.scoop.ScoopConfig.
task: scoop
quality: small
resolution: null          # simulation resolution factor (1 = 64^2 grid); null: the quality's. The field stays on the quality's grid (Fig. 9 transfer)
target_balls: true
n_bad: 6
max_steps: 150
rigid_coupling: shared        # shared | two_phase: ball-fluid coupling (fsc_torchrl.sim.solver docstring)
goal: [0.4, 0.8]
weights: [2.0, 0.25, 0.25]
weight_good: 1.0          # w+
weight_bad: 0.4           # w-
min_balls_for_rest: 2
rigid_balls: true
ball_density: 1.8
slab_speed: 0.0           # m/s: fluid at rest, as the reference's target-ball scene (scoop_balls: U[-2, 2] per slab)
