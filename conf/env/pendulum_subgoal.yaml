# Sanity task for FEDG: Pendulum-v1 with a sub-goal region Omega (the pole within 0.5 rad of
# upright; fsc_torchrl.envs.gym_subgoals). The 2D fluid tasks define no sub-goal, so this is
# where fedg=on runs end to end in a minute:
#   python recipes/train.py env=pendulum_subgoal experiment=cpu/pendulum fedg=on
task: gym
gym_id: Pendulum-v1
max_steps: 200            # gymnasium's time limit (a truncation)
subgoal:
  kind: pendulum_upright
  angle_rad: 0.5          # half-width of Omega around upright (rad)
  reward: 0.05            # r_Omega inside Omega (the authors' indicator scale)
