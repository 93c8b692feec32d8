"""Hydrostatics (2D by default, ``dim=3`` supported).

A tank of still water settles; the pressure ``p = K (1 - J)`` binned by height is compared with
``rho g (H - y)``; total mass must be conserved exactly and kinetic energy must decay.
"""

from __future__ import annotations

import math

import numpy as np

from ..sim.scene import SceneBuilder
from .common import DEFAULT_CFL, case_runner, check, flow_checks, make_solver, n_records, record, tank, time_step
from .measure import FLUID, free_surface_height, kinetic_energy, max_speed, total_mass
from .references import GRAVITY, WATER_DENSITY
from .report import Case, register

PROFILE_TOLERANCE = 0.1  #: largest relative error of the fitted pressure slope and of the profile
KE_DECAY = 0.01  #: the final kinetic energy must be below this fraction of its peak


@case_runner
def run(cells_per_depth: int = 40, dim: int = 2, depth_m: float = 0.1, width_m: float = 0.2,
                duration_s: float = 2.0, density_kg_m3: float = WATER_DENSITY, sound_speed_m_s: float = 10.0,
                viscosity_pa_s: float = 1.0, gravity_m_s2: float = GRAVITY, record_interval_s: float = 0.01,
                settle_fraction: float = 0.2, exclude_cells: int = 2, cfl: float = DEFAULT_CFL,
                seed: int = 0) -> dict:
    """A tank (``width_m`` wide, square in 3D) filled to ``depth_m`` settles under gravity.

    Initially the fluid is uncompressed (J = 1) and drops slightly until the pressure
    ``p = K (1 - J)`` balances gravity; viscosity damps the acoustic sloshing. Recorded every
    ``record_interval_s``: the total mass of active particles (must be identical to the initial
    value: no particle is created or lost), the kinetic energy (must decay far below its peak)
    and, averaged over the last ``settle_fraction`` of the run, the particle pressure binned in
    layers of one cell, excluding ``exclude_cells`` cells at the floor and at the free surface
    (MPM boundary layers). The profile is compared with ``rho g (H - y)`` for the measured
    free-surface height ``H``: the fitted slope ``-dp/dy`` must match ``rho g``.
    """
    g, rho = float(gravity_m_s2), float(density_kg_m3)
    dx = depth_m / int(cells_per_depth)
    domain, fluid = tank(dim, dx, width_m, 1.25 * depth_m, sound_speed_m_s, rho, viscosity_pa_s)
    builder = SceneBuilder(domain, fluid, rng=np.random.default_rng(seed))
    lo = np.array(domain.interior_lo)
    hi = lo + np.array([width_m, depth_m] + ([width_m] if dim == 3 else []))
    builder.add_fluid_box(lo, hi)
    layout, state = builder.build()
    spacing = builder.spacing
    # settling speeds are ~ the free fall over the compression rho g H / K of the column
    flow_speed = math.sqrt(2 * g * depth_m * rho * g * depth_m / fluid.bulk_modulus)
    dt, substeps = time_step(record_interval_s, dx, fluid.sound_speed, flow_speed, cfl)
    solver = make_solver(layout, [state], g, dt=dt, substeps=substeps)

    n_steps = n_records(duration_s, record_interval_s)
    settle_from = int(round((1.0 - settle_fraction) * n_steps))
    ke, mass, n_active, vmax, heights, samples_y, samples_p = [], [], [], [], [], [], []
    horiz = [0] if dim == 2 else [0, 2]

    def observe(i, t):
        p = solver.particles(0)
        ke.append(kinetic_energy(p))
        mass.append(total_mass(p))
        n_active.append(int(p["active"].sum()))
        vmax.append(max_speed(p))
        if i >= settle_from:
            heights.append(free_surface_height(p, lo[horiz], hi[horiz], dx, spacing))
            sel = p["active"] & (p["mat"] == FLUID)
            samples_y.append(p["x"][sel, 1] - lo[1])
            samples_p.append(fluid.bulk_modulus * (1.0 - p["J"][sel].astype(np.float64)))

    ts = record(solver, n_steps, record_interval_s, observe)
    unstable = bool(solver.unstable[0])
    surface = float(np.mean(heights)) - lo[1]  # free surface above the floor (m)
    # volume bookkeeping: the fluid's own volume sum(vol J) spread over the tank's floor, against
    # the measured surface (a lower measured surface means particles packed closer than J says)
    p_end = solver.particles(0)
    fl_end = p_end["active"] & (p_end["mat"] == FLUID)
    floor_area = width_m ** (dim - 1)
    surface_from_j = float(np.sum(p_end["vol"][fl_end].astype(np.float64) * p_end["J"][fl_end]) / floor_area)
    on_wall = np.zeros(int(fl_end.sum()), dtype=bool)
    x_end = p_end["x"][fl_end]
    for axis in range(dim):
        for limit in (domain.interior_lo[axis], domain.interior_hi[axis]):
            on_wall |= np.abs(x_end[:, axis] - limit) < 1e-3 * spacing
    floor_layer = int(np.sum(x_end[:, 1] - lo[1] < spacing))
    mid_layer = int(np.sum(np.abs(x_end[:, 1] - lo[1] - 0.5 * surface) < 0.5 * spacing))
    y_all, p_all = np.concatenate(samples_y), np.concatenate(samples_p)
    edges = np.arange(0.0, surface + dx, dx)
    centers, p_mean, p_std, counts = [], [], [], []
    for k in range(len(edges) - 1):
        sel = (y_all >= edges[k]) & (y_all < edges[k + 1])
        if sel.sum() == 0:
            continue
        centers.append(0.5 * (edges[k] + edges[k + 1])); p_mean.append(float(p_all[sel].mean()))
        p_std.append(float(p_all[sel].std())); counts.append(int(sel.sum()))
    centers, p_mean = np.asarray(centers), np.asarray(p_mean)
    fit = (centers >= exclude_cells * dx) & (centers <= surface - exclude_cells * dx)
    slope, intercept = np.polyfit(centers[fit], p_mean[fit], 1)
    expected = rho * g
    slope_rel_err = abs(-slope - expected) / expected
    p_ref = rho * g * (surface - centers)
    profile_err = float(np.max(np.abs(p_mean[fit] - p_ref[fit])) / (rho * g * surface))
    ke_arr = np.asarray(ke)
    ke_peak = float(ke_arr.max())
    ke_final = float(ke_arr[-1])
    mass_drift = float(max(abs(m - mass[0]) for m in mass))
    checks = {
        "pressure_slope": check(float(slope_rel_err), PROFILE_TOLERANCE, slope_rel_err < PROFILE_TOLERANCE,
                                "relative error of the fitted -dp/dy against rho g"),
        "pressure_profile": check(profile_err, PROFILE_TOLERANCE, profile_err < PROFILE_TOLERANCE,
                                  "max |p - rho g (H - y)| / (rho g H) over the fitted layers"),
        "mass_conserved": check(mass_drift, 0.0, mass_drift == 0.0 and len(set(n_active)) == 1,
                                "max |M(t) - M(0)| (kg), exact; active particle count constant"),
        "kinetic_energy_decays": check(ke_final / ke_peak if ke_peak > 0 else 0.0, KE_DECAY,
                                       ke_final < KE_DECAY * ke_peak, "final / peak kinetic energy"),
        **flow_checks(fluid, max(vmax), unstable),
    }
    return {
        "case": "hydrostatic", "dim": dim,
        "params": {"density_kg_m3": rho, "sound_speed_m_s": fluid.sound_speed, "bulk_modulus_pa": fluid.bulk_modulus,
                   "gravity_m_s2": g, "dx_m": dx, "dt_s": dt, "substeps_per_record": substeps,
                   "n_particles": int(layout.capacity), "grid": list(domain.res)},
        "t": ts, "kinetic_energy": ke, "total_mass": mass, "n_active": n_active, "max_particle_speed": vmax,
        "free_surface_height_m": surface,
        "profile": {"y_m": centers.tolist(), "pressure_pa": p_mean.tolist(), "pressure_std_pa": p_std,
                    "count": counts, "reference_pa": p_ref.tolist(), "fitted": fit.tolist()},
        "fit": {"slope_pa_per_m": float(slope), "intercept_pa": float(intercept),
                "expected_slope_pa_per_m": -expected,
                "slope_rel_error": float(slope_rel_err), "fitted_surface_m": float(-intercept / slope),
                "max_profile_error_rel": profile_err},
        "volume": {"initial_depth_m": depth_m, "surface_from_J_m": surface_from_j, "measured_surface_m": surface,
                   "particles_on_wall_planes_final": int(on_wall.sum()),
                   "particles_in_floor_layer_final": floor_layer, "particles_in_mid_depth_layer_final": mid_layer,
                   "note": ("surface_from_J = sum(vol J) / floor area is where the surface would be if the "
                            "particles filled the volume their J says; layers are one particle spacing thick")},
        "mass_initial_kg": mass[0], "mass_final_kg": mass[-1], "mass_max_abs_drift_kg": mass_drift,
        "kinetic_energy_peak": ke_peak, "kinetic_energy_final": ke_final,
        "checks": checks,
        "units": {"t": "s", "kinetic_energy": "J (J/m in 2D)", "total_mass": "kg (kg/m in 2D)",
                  "pressure": "Pa (N/m in 2D)", "y": "m above the floor"},
    }


def summary(result: dict) -> list:
    f = result["fit"]
    ke_ratio = result["kinetic_energy_final"] / max(result["kinetic_energy_peak"], 1e-300)
    lines = [f"hydrostatic: -dp/dy = {-f['slope_pa_per_m']:.1f} Pa/m vs rho g = {-f['expected_slope_pa_per_m']:.1f}"
             f" Pa/m (relative error {f['slope_rel_error']:.3%}); max profile error "
             f"{f['max_profile_error_rel']:.3%} of rho g H",
             f"hydrostatic: mass drift {result['mass_max_abs_drift_kg']:.3g} kg of "
             f"{result['mass_initial_kg']:.6g}; KE final/peak {ke_ratio:.2e}"]
    vol = result.get("volume")
    if vol:
        lines.append(f"hydrostatic: surface {vol['measured_surface_m'] * 1e3:.2f} mm (from sum(vol J): "
                     f"{vol['surface_from_J_m'] * 1e3:.2f} mm, initial {vol['initial_depth_m'] * 1e3:.2f} mm); "
                     f"floor layer holds {vol['particles_in_floor_layer_final']} particles vs "
                     f"{vol['particles_in_mid_depth_layer_final']} at mid depth")
    return lines


def plot(result: dict):
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    prof = result["profile"]
    y, pr, ref = np.asarray(prof["y_m"]), np.asarray(prof["pressure_pa"]), np.asarray(prof["reference_pa"])
    H = result["free_surface_height_m"]
    fit = np.asarray(prof["fitted"], dtype=bool)
    ax1.plot(ref, H - y, "k-", label=r"$\rho g (H - y)$")
    ax1.plot(pr[fit], (H - y)[fit], "o", ms=3, color="C0", label="MPM, K(1-J) binned (fitted layers)")
    ax1.plot(pr[~fit], (H - y)[~fit], "x", ms=4, color="C3", label="excluded boundary layers")
    ax1.invert_yaxis(); ax1.set_xlabel("pressure (Pa; N/m in 2D)"); ax1.set_ylabel("depth H - y (m)")
    ax1.legend(fontsize=7); ax1.grid(alpha=0.3)
    ax1.set_title(f"slope error {result['fit']['slope_rel_error']:.2%}", fontsize=9)
    ke = np.asarray(result["kinetic_energy"])
    ax2.semilogy(result["t"][1:], np.maximum(ke[1:], 1e-30), color="C1")
    ax2.set_xlabel("t (s)"); ax2.set_ylabel("kinetic energy (J; J/m in 2D)"); ax2.grid(alpha=0.3)
    ke_ratio = result["kinetic_energy_final"] / max(result["kinetic_energy_peak"], 1e-300)
    ax2.set_title(f"KE final/peak {ke_ratio:.1e}; mass drift {result['mass_max_abs_drift_kg']:.1g} kg", fontsize=9)
    fig.suptitle(f"Hydrostatic tank ({result['dim']}D, {result['params']['cells_per_depth']} cells over the depth)",
                 fontsize=10)
    return fig


CASE = register(Case("hydrostatic", run, summary, plot))
