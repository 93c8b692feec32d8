# Flat boxes (width = 2 x height) of density ratio 0.3/0.5/0.8 floating in 2D and 3D pools
# (fsc_torchrl.validation.flotation). ~2 min (2D) + ~3 min (3D) on two CPU cores.
name: flotation
dims: [2, 3]
density_ratios: [0.3, 0.5, 0.8]
cells_per_size: 12       # 2D: grid cells over the box height
duration_s: 2.5          # s, 2D
sound_speed_m_s: 30.0    # m/s, 2D
cells_per_size_3d: 4     # 3D: grid cells over the box height (3D cost ~ cells^4)
duration_3d_s: 2.0       # s, 3D
sound_speed_3d_m_s: 20.0 # m/s, 3D
pool_width_size: 8.0     # pool width in box heights, 2D
pool_width_size_3d: 6.0  # pool width (and depth along z) in box heights, 3D
size_m: 0.04             # m, box height
viscosity_pa_s: 1.0      # Pa s: damps heave and sloshing
seed: 0
rigid_coupling: shared   # shared | two_phase (SolverConfig.rigid_coupling)
