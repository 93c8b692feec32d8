# Still water settling in a 2D tank: pressure profile vs rho g (H - y), exact mass conservation,
# kinetic-energy decay (fsc_torchrl.validation.hydrostatic). ~15 s on one CPU core.
name: hydrostatic
cells_per_depth: 40      # grid cells over the water depth
dim: 2
depth_m: 0.1             # m, initial water depth
width_m: 0.2             # m, tank width (and depth in 3D)
duration_s: 2.0          # s
density_kg_m3: 1000.0
sound_speed_m_s: 10.0    # m/s: a modest K = 1e5 Pa (settling speeds < 0.2 m/s)
viscosity_pa_s: 1.0      # Pa s: damps the acoustic sloshing (does not change the hydrostatic state)
gravity_m_s2: 9.81
record_interval_s: 0.01  # s
settle_fraction: 0.2     # pressure profile averaged over this last fraction of the run
exclude_cells: 2         # cells at the floor and at the surface left out of the fit
cfl: 0.4
seed: 0
