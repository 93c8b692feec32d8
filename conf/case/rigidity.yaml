# A heavy shape-matched cross spinning and sinking in a pool keeps every pairwise particle
# distance (fsc_torchrl.validation.rigidity). ~1-2 min on one CPU core.
name: rigidity
dims: [2, 3]
cells_per_size: 12       # 2D: grid cells over the cross's arm length
duration_s: 0.4          # s, 2D
cells_per_size_3d: 6     # 3D
duration_3d_s: 0.3       # s, 3D
pool_width_size_3d: 4.0  # 3D pool width in arm lengths (2D: 6)
angular_speed_rad_s: 30.0
density_ratio: 8.0       # body / fluid density (steel-like: keeps spinning against the fluid)
sound_speed_m_s: 25.0    # m/s: > 10x the tip speed (30 rad/s x 0.05 m) and the flow it stirs
min_rotation_rad: 0.5    # the body must turn at least this much (rad)
seed: 0
