# Martin & Moyce (1952) dam break, n^2 = 2: a water column a wide and 2a high collapses in the
# corner of a 2D tank (fsc_torchrl.validation.dam_break). ~1 min on one CPU core.
name: dam_break
cells_per_a: 64          # grid cells across the column width a (4 particles per cell)
duration_s: 0.3          # s (T = t sqrt(2g/a) up to 5.6)
a_m: 0.05715             # m, column width (2.25 in)
tank_length_a: 10.0      # tank length in units of a (the front reaches ~8.5a at 0.3 s)
tank_height_a: 2.5       # tank height in units of a
density_kg_m3: 1000.0    # water
sound_speed_m_s: 30.0    # m/s: K = rho c^2 = 9e5 Pa; > 10x the flow speed (~2 m/s)
viscosity_pa_s: 0.001    # water
gravity_m_s2: 9.81
record_interval_s: 0.005 # s between samples of front and height
speed_window_s: 0.02     # s, window of the least-squares front-speed fits
cfl: 0.4                 # (c + u) dt / dx
seed: 0
