# Light rigid balls rise from rest through still fluid, vs the ideal inviscid 2D cylinder, at two grid
# resolutions and with both rigid-fluid couplings (fsc_torchrl.validation.buoyant_rise). Documents a
# known limit: with the shared coupling a ball 1-3 cells in radius drags fluid nodes with it and rises far
# slower than the ideal (near a tracer); two_phase about twice as fast. ~50 s, one core.
name: buoyant_rise
resolutions: [64, 128]             # grid cells per tank side (1.28 and 2.56 cells per ball radius)
density_ratios: [0.16, 0.56, 0.875]  # ball / fluid density (0.56: the scoop task's 1.8 / 3.2)
radius_m: 0.02
depth_m: 0.25                # m, ball centre below the initial free surface
fluid_density_kg_m3: 3.2     # kg/m^2 (2D); the scoop task's fluid
bulk_modulus: 1400.0         # Pa (speed of sound 21 m/s)
gravity_m_s2: 60.0
duration_s: 0.4
record_interval_s: 0.008     # s, one control step
rise_window_s: 0.2           # s, mean rise speed over this (or until the ball reaches the surface)
accel_window_s: 0.04         # s, quadratic fit for the initial acceleration
tank_m: 1.0                  # m, square tank side
surface_height_m: 0.5        # m, initial free surface (domain coordinates)
viscosity_pa_s: 0.0
max_grid_speed_m_s: 10.0     # grid speed clamp, as in the tasks
dt_at_res64_s: 4.0e-4        # substep at res 64; dt = dt_at_res64_s * 64 / res
drag_coefficient: 1.0        # C_d of the terminal-speed estimate (order of magnitude only)
resolution_ratio: 0.56       # density ratio whose rise must speed up on the finer grid (and with two_phase)
couplings: [shared, two_phase]  # SolverConfig.rigid_coupling values to compare
seed: 0
