"""Dam break (2D): Martin & Moyce (1952), n^2 = 2.

A water column of width ``a = 2.25 in = 0.05715 m`` and height ``2a`` collapses in the corner of a
long tank. Records the surge front and the residual column height at the left wall; compares the
front speed with the shallow-water bound ``2 sqrt(g 2a)`` (Ritter) and the front positions with
approximate readings of Martin & Moyce's data.
"""

from __future__ import annotations

import math

import numpy as np

from ..sim.scene import SceneBuilder
from .common import DEFAULT_CFL, case_runner, check, flow_checks, make_solver, n_records, record, tank, time_step
from .measure import FLUID, interp_series, max_speed, snapshot, windowed_speed
from .references import (GRAVITY, MARTIN_MOYCE_A, MARTIN_MOYCE_FRONT, MARTIN_MOYCE_HEIGHT, WATER_DENSITY,
                         WATER_VISCOSITY)
from .report import Case, register, scatter_snapshot

#: Non-dimensional times T at which the simulated front is compared with Martin & Moyce.
COMPARE_T = (1.0, 2.0, 3.0)
SNAPSHOT_T = (1.0, 2.0, 3.0, 4.0)  #: non-dimensional times T of the particle snapshots in the plot


@case_runner
def run(cells_per_a: int = 64, duration_s: float = 0.3, a_m: float = MARTIN_MOYCE_A,
              tank_length_a: float = 10.0, tank_height_a: float = 2.5, density_kg_m3: float = WATER_DENSITY,
              sound_speed_m_s: float = 30.0, viscosity_pa_s: float = WATER_VISCOSITY,
              gravity_m_s2: float = GRAVITY, record_interval_s: float = 0.005, speed_window_s: float = 0.02,
              cfl: float = DEFAULT_CFL, seed: int = 0) -> dict:
    """Collapse of a ``a x 2a`` water column (Martin & Moyce 1952, n^2 = 2) in a 2D tank.

    The column sits in the lower-left corner of a tank ``tank_length_a * a`` long and
    ``tank_height_a * a`` high with slip walls (Martin & Moyce's tank was long enough that the
    front never reached its end). The grid has ``cells_per_a`` cells across the column (4 fluid
    particles per cell). Every ``record_interval_s``:

    ``front``
        the farthest fluid position from the left wall (m): max particle x + half a particle
        spacing - wall position (so that ``front = a`` at ``t = 0``);
    ``height``
        the fluid height at the left wall (m): max y of the fluid particles within one cell of
        the wall + half a particle spacing - floor position (``2a`` at ``t = 0``).

    ``comparison`` holds the maximum front speed (least-squares slopes over windows of
    ``speed_window_s``) against the shallow-water (Ritter) bound ``2 sqrt(g * 2a)``, which the
    front of an ideal, frictionless column of height ``2a`` reaches only asymptotically, and the
    front ``Z = x/a`` at ``T = t sqrt(2g/a)`` = 1, 2, 3 against approximate readings of Martin &
    Moyce's data (:data:`MARTIN_MOYCE_FRONT`). Known from the literature: inviscid simulations
    run ahead of the measured front early on (the experiment's release of the column and floor
    friction slow the start), and the later front speed of the experiment, dZ/dT ~ 1.4 over
    T in [2, 3], stays well below the bound dZ/dT = 2.
    """
    a, g, rho = float(a_m), float(gravity_m_s2), float(density_kg_m3)
    dx = a / int(cells_per_a)
    domain, fluid = tank(2, dx, tank_length_a * a, tank_height_a * a, sound_speed_m_s, rho, viscosity_pa_s)
    builder = SceneBuilder(domain, fluid, rng=np.random.default_rng(seed))
    lo = np.array(domain.interior_lo)
    builder.add_fluid_box(lo, lo + np.array([a, 2.0 * a]))
    layout, state = builder.build()
    spacing = builder.spacing
    bound = 2.0 * math.sqrt(g * 2.0 * a)  # m/s, Ritter's front speed for depth 2a
    dt, substeps = time_step(record_interval_s, dx, fluid.sound_speed, bound, cfl)
    solver = make_solver(layout, [state], g, dt=dt, substeps=substeps)

    t_nd = math.sqrt(2.0 * g / a)  # T = t * t_nd
    snaps, fronts, heights, vmax = {}, [], [], []

    def observe(i, t):
        p = solver.particles(0)
        x = p["x"][p["active"] & (p["mat"] == FLUID)]
        fronts.append(float(x[:, 0].max() + 0.5 * spacing - lo[0]))
        near = x[:, 0] <= lo[0] + dx
        heights.append(float(x[near, 1].max() + 0.5 * spacing - lo[1]) if near.any() else 0.0)
        vmax.append(max_speed(p))
        for T in SNAPSHOT_T:
            if T not in snaps and t * t_nd >= T:
                snaps[T] = snapshot(p)

    ts = record(solver, n_records(duration_s, record_interval_s), record_interval_s, observe)
    unstable = bool(solver.unstable[0])
    max_front_speed = float(windowed_speed(ts, fronts, speed_window_s).max())
    T_arr, Z = np.asarray(ts) * t_nd, np.asarray(fronts) / a
    mm_t, mm_z = np.array(MARTIN_MOYCE_FRONT).T
    # late front speed in Martin & Moyce's units, from the simulated series over T in [2, 3]
    late = (T_arr >= 2.0) & (T_arr <= 3.0)
    dzdt_sim = float(np.polyfit(T_arr[late], Z[late], 1)[0]) if late.sum() > 2 else None
    mm_late = (mm_t >= 2.0) & (mm_t <= 3.0)
    dzdt_mm = float(np.polyfit(mm_t[mm_late], mm_z[mm_late], 1)[0])
    fronts_arr = np.asarray(fronts)
    max_retreat = float(np.max(np.maximum.accumulate(fronts_arr) - fronts_arr))

    comparison = {
        "max_front_speed_m_s": max_front_speed,
        "shallow_water_bound_m_s": bound,
        "front_speed_over_bound": max_front_speed / bound,
        "late_front_speed_dZ_dT_sim": dzdt_sim,
        "late_front_speed_dZ_dT_martin_moyce": dzdt_mm,
        "shallow_water_bound_dZ_dT": bound / math.sqrt(2.0 * g * a),
        "front_Z_at_T": [{"T": T, "Z_sim": interp_series(T_arr, Z, T), "Z_martin_moyce_approx":
                          interp_series(mm_t, mm_z, T)} for T in COMPARE_T],
        "note": ("Martin & Moyce values are approximate readings of their n^2 = 2, a = 2.25 in data; "
                 "inviscid simulations are known to lead the measured front at early times (gate release, "
                 "floor friction)."),
    }
    checks = {
        "front_speed_below_bound": check(max_front_speed, bound, max_front_speed < bound,
                                         "max front speed (m/s) < shallow-water bound 2 sqrt(2 g a)"),
        "front_monotonic": check(max_retreat, dx, max_retreat <= dx,
                                 "largest retreat of the front below its running maximum (m) <= one cell"),
        **flow_checks(fluid, max(vmax), unstable),
    }
    return {
        "case": "dam_break", "dim": 2,
        "params": {"density_kg_m3": rho, "sound_speed_m_s": fluid.sound_speed, "bulk_modulus_pa": fluid.bulk_modulus,
                   "dx_m": dx, "dt_s": dt, "substeps_per_record": substeps, "n_particles": int(layout.capacity),
                   "grid": list(domain.res), "tank_free_length_m": float(domain.interior_hi[0] - lo[0]),
                   "boundary": "slip"},
        "a": a, "g": g,
        "t": ts, "front": fronts, "height": heights, "max_particle_speed": vmax,
        "comparison": comparison, "checks": checks,
        "units": {"t": "s", "front": "m", "height": "m", "a": "m", "g": "m/s^2", "max_particle_speed": "m/s"},
        "_snapshots": {f"T={T:g}": s for T, s in snaps.items()},
        "_domain": {"lo": list(domain.interior_lo), "hi": list(domain.interior_hi)},
    }


def summary(result: dict) -> list:
    c = result["comparison"]
    lines = [f"dam_break: max front speed {c['max_front_speed_m_s']:.2f} m/s "
             f"{'<' if c['max_front_speed_m_s'] < c['shallow_water_bound_m_s'] else '>='} "
             f"shallow-water bound {c['shallow_water_bound_m_s']:.2f} m/s"]
    for e in c["front_Z_at_T"]:
        zs = "n/a" if e["Z_sim"] is None else f"{e['Z_sim']:.2f}"
        zm = "n/a" if e["Z_martin_moyce_approx"] is None else f"{e['Z_martin_moyce_approx']:.2f}"
        lines.append(f"dam_break: front Z = x/a at T = {e['T']:g}: {zs} (Martin & Moyce ~{zm})")
    if c["late_front_speed_dZ_dT_sim"] is not None:
        lines.append(f"dam_break: front speed dZ/dT over T in [2, 3]: {c['late_front_speed_dZ_dT_sim']:.2f} "
                     f"(Martin & Moyce ~{c['late_front_speed_dZ_dT_martin_moyce']:.2f}, bound "
                     f"{c['shallow_water_bound_dZ_dT']:.2f})")
    return lines


def plot(result: dict):
    import matplotlib.pyplot as plt

    a, g = result["a"], result["g"]
    t = np.asarray(result["t"])
    snaps = result.get("_snapshots", {})
    fig = plt.figure(figsize=(11, 6.2 if snaps else 4))
    gs = fig.add_gridspec(2 if snaps else 1, 4, height_ratios=[2.2, 1] if snaps else None)
    ax1 = fig.add_subplot(gs[0, :2])
    T = t * math.sqrt(2 * g / a)
    ax1.plot(T, np.asarray(result["front"]) / a, "-", color="C0", label="MPM (this solver)")
    mt, mz = np.array(MARTIN_MOYCE_FRONT).T
    ax1.plot(mt, mz, "ks", mfc="none", label="Martin & Moyce 1952 (approx. readings)")
    ax1.plot(T, 1 + 2 * T, ":", color="gray", label="shallow-water bound dZ/dT = 2")
    ax1.set_xlim(0, T.max()); ax1.set_ylim(0, max(np.asarray(result["front"]).max() / a * 1.05, 5))
    ax1.set_xlabel(r"$T = t\,\sqrt{2g/a}$"); ax1.set_ylabel(r"front $Z = x/a$"); ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3); ax1.set_title("surge front", fontsize=9)
    ax2 = fig.add_subplot(gs[0, 2:])
    tau = t * math.sqrt(g / a)
    ax2.plot(tau, np.asarray(result["height"]) / (2 * a), "-", color="C1", label="MPM (this solver)")
    ht, hh = np.array(MARTIN_MOYCE_HEIGHT).T
    ax2.plot(ht, hh, "ks", mfc="none", label="Martin & Moyce 1952 (approx. readings)")
    ax2.set_xlim(0, tau.max()); ax2.set_ylim(0, 1.05)
    ax2.set_xlabel(r"$\tau = t\,\sqrt{g/a}$"); ax2.set_ylabel(r"height at the wall $H = h/(2a)$")
    ax2.legend(fontsize=7); ax2.grid(alpha=0.3); ax2.set_title("residual column", fontsize=9)
    if snaps:
        for k, (label, snap) in enumerate(list(snaps.items())[:4]):
            scatter_snapshot(fig.add_subplot(gs[1, k]), snap, result.get("_domain"), label)
    fig.suptitle(f"Dam break (a = {a} m, {result['params']['cells_per_a']} cells per a, "
                 f"c = {result['params']['sound_speed_m_s']:.0f} m/s)", fontsize=10)
    return fig


CASE = register(Case("dam_break", run, summary, plot))
