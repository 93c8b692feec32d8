"""Physics validation cases for the MPM simulator (plain Python + NumPy, no kernels).

Each case builds a small scene, runs it and measures a physical invariant or a classic
benchmark; it returns a JSON-serialisable dict of results (time series as lists), the
parameters used (units in the key names, and a ``"units"`` entry), and a ``"checks"`` entry:
``{name: {"value", "limit", "passed", "description"}}``. Keys that start with ``"_"`` hold bulky
data for plots only (particle snapshots) and are dropped by :func:`to_json`.

Cases (:data:`CASES`):

``dam_break`` (2D)
    Martin & Moyce (1952): a water column of width ``a = 2.25 in = 0.05715 m`` and height ``2a``
    collapses in the corner of a long tank. Records the surge front and the residual column
    height at the left wall; compares the front speed with the shallow-water bound
    ``2 sqrt(g 2a)`` (Ritter) and the front positions with approximate readings of Martin &
    Moyce's data.
``hydrostatic`` (2D by default, ``dim=3`` supported)
    A tank of still water settles; the pressure ``p = K (1 - J)`` binned by height is compared
    with ``rho g (H - y)``; total mass must be conserved exactly and kinetic energy must decay.
``flotation`` (2D and 3D in one case, see ``dims``)
    Wide flat boxes (width = 2 x height, hydrostatically stable upright for every density
    ratio) of density ratio 0.3-0.8 settle on a pool; their draft must be ``ratio x size``
    within one grid cell and they must stay upright.
``rigidity`` (2D and 3D, see ``dims``)
    A shape-matched body spun up and dropped into a pool tumbles; every pairwise distance of
    its particles must keep its initial value (max relative error < 1e-3).
``buoyant_rise`` (2D, several grid resolutions, both rigid-fluid couplings)
    Light rigid balls (density ratio 0.16-0.875) rise from rest through still fluid; their
    rise speed and initial acceleration against the ideal inviscid cylinder (added mass 1,
    drag-limited terminal speed with C_d = 1). Documents a known limit: with the ``shared``
    coupling a ball 1-3 cells in radius drags fluid nodes along and rises far slower than that,
    ``two_phase`` about twice as fast; the checks are invariants (lighter rises faster, every
    light ball rises, the finer grid rises faster, two_phase rises faster than shared).

Every function takes resolution / duration arguments so that tests can run it small.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Callable, Dict, Optional, Sequence

import numpy as np

from . import geometry
from .config import Domain, FluidMaterial, SolverConfig
from .materials import Material
from .scene import SceneBuilder
from .solver import MPMSolver

# ----------------------------------------------------------------------------------------------
# physical constants and reference data
# ----------------------------------------------------------------------------------------------
GRAVITY = 9.81  #: m/s^2, acts along -y
WATER_DENSITY = 1000.0  #: kg/m^3 (the 2D solver reads it per unit area: kg/m^2 per metre of depth)
WATER_VISCOSITY = 1.0e-3  #: Pa s, water at 20 C
MARTIN_MOYCE_A = 0.05715  #: m, column width a = 2.25 in of Martin & Moyce's n^2 = 2 series
SOUND_SPEED_FACTOR = 10.0  #: the speed of sound must exceed the flow speed by this factor
DEFAULT_CFL = 0.4  #: (sound speed + flow speed) * dt / dx

#: Martin & Moyce (1952), n^2 = 2 (column height 2a), a = 2.25 in: surge front ``Z = x / a`` vs
#: ``T = t sqrt(2 g / a)``. APPROXIMATE values as read off their published figure/tables (the
#: digitisation commonly used in the SPH/VOF literature; uncertainty a few hundredths in T and Z).
MARTIN_MOYCE_FRONT = (
    (0.41, 1.11), (0.84, 1.22), (1.19, 1.44), (1.43, 1.67), (1.63, 1.89), (1.83, 2.11), (1.98, 2.33),
    (2.20, 2.56), (2.32, 2.78), (2.51, 3.00), (2.65, 3.22), (2.83, 3.44), (2.98, 3.67), (3.11, 3.89),
    (3.33, 4.11),
)
#: Martin & Moyce (1952), same series: residual column height ``H = h / (2a)`` at the left wall vs
#: ``tau = t sqrt(g / a)``. APPROXIMATE readings, as above.
MARTIN_MOYCE_HEIGHT = (
    (0.56, 0.94), (0.77, 0.89), (0.93, 0.83), (1.08, 0.78), (1.28, 0.72), (1.46, 0.67), (1.66, 0.61),
    (1.84, 0.56), (2.00, 0.50), (2.21, 0.44), (2.45, 0.39), (2.70, 0.33), (3.06, 0.28), (3.44, 0.22),
    (4.20, 0.17), (5.25, 0.11), (7.40, 0.06),
)
#: Non-dimensional times T at which the simulated front is compared with Martin & Moyce.
DAM_BREAK_COMPARE_T = (1.0, 2.0, 3.0)

FLUID, RIGID = int(Material.FLUID), int(Material.RIGID)


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def time_step(record_interval: float, dx: float, sound_speed: float, flow_speed: float,
              cfl: float = DEFAULT_CFL) -> tuple:
    """Substep ``dt`` (s) and substeps per control step so that one control step lasts exactly
    ``record_interval`` (s) and ``(sound_speed + flow_speed) dt / dx <= cfl``."""
    dt_max = cfl * dx / (sound_speed + flow_speed)
    substeps = max(1, math.ceil(record_interval / dt_max - 1e-9))
    return record_interval / substeps, substeps


def bulk_modulus_for(sound_speed: float, density: float) -> float:
    """K (Pa) giving a speed of sound ``sqrt(K / rho)``."""
    return density * sound_speed**2


BOUNDARY_CELLS = 3  #: wall thickness of every validation tank (cells)


def _tank(dim: int, dx: float, width_m: float, height_m: float, sound_speed_m_s: float, density_kg_m3: float,
          viscosity_pa_s: float) -> tuple:
    """``(domain, fluid)``: a slip-walled tank whose interior is ``width_m`` wide (also along z
    in 3D) and ``height_m`` high, and water-like fluid of the given speed of sound."""
    n_w = int(round(width_m / dx)) + 2 * BOUNDARY_CELLS
    n_h = int(round(height_m / dx)) + 2 * BOUNDARY_CELLS
    size = (n_w * dx, n_h * dx) + ((n_w * dx,) if dim == 3 else ())
    domain = Domain(size, dx=dx, boundary="slip", boundary_cells=BOUNDARY_CELLS)
    fluid = FluidMaterial(density=density_kg_m3, bulk_modulus=bulk_modulus_for(sound_speed_m_s, density_kg_m3),
                          viscosity=viscosity_pa_s)
    return domain, fluid


def kinetic_energy(p: dict, mat: int = FLUID) -> float:
    """Kinetic energy (J; J/m in 2D) of the active particles of material ``mat``."""
    sel = p["active"] & (p["mat"] == mat)
    m = p["mass"][sel].astype(np.float64)
    v = p["v"][sel].astype(np.float64)
    return float(0.5 * np.sum(m * np.sum(v * v, axis=1)))


def total_mass(p: dict) -> float:
    """Sum of the masses of all active particles (kg), accumulated in float64."""
    return float(np.sum(p["mass"][p["active"]].astype(np.float64)))


def free_surface_height(p: dict, region_lo, region_hi, strip: float, spacing: float) -> float:
    """Free-surface height (m) of the fluid in the horizontal box ``[region_lo, region_hi]``
    (coordinates of the horizontal axes: x, or x and z): the median over strips of width
    ``strip`` of the highest fluid particle, plus half a particle spacing (the particle's own
    extent)."""
    sel = p["active"] & (p["mat"] == FLUID)
    x = p["x"][sel]
    horiz = [0] if x.shape[1] == 2 else [0, 2]
    lo, hi = np.asarray(region_lo, dtype=float), np.asarray(region_hi, dtype=float)
    inside = np.all((x[:, horiz] >= lo) & (x[:, horiz] <= hi), axis=1)
    x = x[inside]
    if len(x) == 0:
        raise ValueError("no fluid particle in the free-surface measurement region")
    cells = np.floor((x[:, horiz] - lo) / strip).astype(np.int64)
    key = cells[:, 0] if len(horiz) == 1 else cells[:, 0] * 100003 + cells[:, 1]
    order = np.argsort(key)
    key, y = key[order], x[order, 1]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    tops = np.maximum.reduceat(y, starts)
    return float(np.median(tops) + 0.5 * spacing)


def _interp_series(t: Sequence[float], y: Sequence[float], at: float) -> Optional[float]:
    t, y = np.asarray(t), np.asarray(y)
    if len(t) == 0 or at < t[0] or at > t[-1]:
        return None
    return float(np.interp(at, t, y))


def _windowed_speed(t, x, window: float) -> np.ndarray:
    """Slope of least-squares lines through ``(t, x)`` over sliding windows of ``window`` s."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    dt = np.median(np.diff(t))
    w = max(2, int(round(window / dt)) + 1)
    out = []
    for i in range(len(t) - w + 1):
        out.append(np.polyfit(t[i:i + w], x[i:i + w], 1)[0])
    return np.asarray(out)


def _check(value, limit, passed, description) -> dict:
    return {"value": value, "limit": limit, "passed": bool(passed), "description": description}


def _flow_checks(fluid: FluidMaterial, max_speed: float, unstable: bool, suffix: str = "") -> dict:
    """The checks every case makes: weakly compressible enough, and finite."""
    return {
        f"sound_speed_10x_flow{suffix}": _check(fluid.sound_speed / max_speed, SOUND_SPEED_FACTOR,
                                                fluid.sound_speed >= SOUND_SPEED_FACTOR * max_speed,
                                                "speed of sound / max particle speed >= 10"),
        f"stable{suffix}": _check(unstable, False, not unstable, "simulation stayed finite"),
    }


def _finish(result: dict, t_start: float) -> dict:
    result["wall_clock_s"] = round(time.time() - t_start, 2)
    result["all_checks_passed"] = bool(all(c["passed"] for c in result["checks"].values()))
    return result


def _snapshot(p: dict, every: int = 1) -> dict:
    sel = p["active"]
    return {"x": p["x"][sel][::every].astype(np.float32), "mat": p["mat"][sel][::every]}


def _body_in_pool_envs(domain: Domain, fluid: FluidMaterial, shape, centre, densities: Sequence[float],
                       pool_lo, pool_hi, seed: int, displaced_volume: bool = False) -> tuple:
    """``(layout, states, spacing)``: one env per body density, all on one shared layout (same
    capacity). Env ``k`` holds ``shape`` sampled on a regular lattice at the fluid's particle
    spacing at ``centre`` (density ``densities[k]``) in a pool of fluid filling the box
    ``[pool_lo, pool_hi]`` on a jittered lattice, less the fluid inside the body. With
    ``displaced_volume`` the body's particles together stand for the volume of the fluid left
    out (so that its mass is exactly ``density / fluid density`` x that fluid's mass; a small
    body's lattice count and the jittered fluid count in it differ by up to ~20%)."""
    centre = np.asarray(centre, dtype=np.float64)

    def build(k, capacity=None):
        builder = SceneBuilder(domain, fluid, rng=np.random.default_rng(seed + k))
        sp = builder.spacing
        body = geometry.sample_shape(shape, centre, sp, domain.dim)
        pts = geometry.jittered_lattice(pool_lo, pool_hi, sp, np.random.default_rng(seed + 1000 + k), 1.0)
        inside = shape.contains(pts - centre)
        body_sp = sp * (inside.sum() / len(body)) ** (1.0 / domain.dim) if displaced_volume else None
        builder.add_body(body, density=float(densities[k]), spacing=body_sp)
        builder.add_fluid(pts[~inside])
        return builder.build(capacity), sp

    capacity = max(build(k)[0][0].capacity for k in range(len(densities)))
    states, layout, spacing = [], None, None
    for k in range(len(densities)):
        (lay, st), spacing = build(k, capacity)
        if layout is not None and lay != layout:
            raise RuntimeError("the envs of a batched validation case must share one layout")
        layout = lay
        states.append(st)
    return layout, states, spacing


def _env_particles(solver: MPMSolver) -> list:
    """Every env's particles as one dict per env, from a single copy off the device."""
    every = solver.particles(None)
    return [{name: a[k] for name, a in every.items()} for k in range(solver.num_envs)]


def _tilt(rotation: np.ndarray) -> float:
    """Angle (rad) between a body's up axis and the world's y axis (2D: |rotation angle|)."""
    return float(math.acos(float(np.clip(rotation[1, 1], -1.0, 1.0))))


def _rotation_angle(r: np.ndarray) -> float:
    """Angle (rad) of the rotation matrix ``r``."""
    if r.shape == (2, 2):
        return abs(math.atan2(r[1, 0], r[0, 0]))
    return float(math.acos(float(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))


# ----------------------------------------------------------------------------------------------
# dam break
# ----------------------------------------------------------------------------------------------
def dam_break(cells_per_a: int = 64, duration_s: float = 0.3, a_m: float = MARTIN_MOYCE_A,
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
    t_start = time.time()
    a, g, rho = float(a_m), float(gravity_m_s2), float(density_kg_m3)
    dx = a / int(cells_per_a)
    domain, fluid = _tank(2, dx, tank_length_a * a, tank_height_a * a, sound_speed_m_s, rho, viscosity_pa_s)
    builder = SceneBuilder(domain, fluid, rng=np.random.default_rng(seed))
    lo = np.array(domain.interior_lo)
    builder.add_fluid_box(lo, lo + np.array([a, 2.0 * a]))
    layout, state = builder.build()
    spacing = builder.spacing
    bound = 2.0 * math.sqrt(g * 2.0 * a)  # m/s, Ritter's front speed for depth 2a
    dt, substeps = time_step(record_interval_s, dx, fluid.sound_speed, bound, cfl)
    solver = MPMSolver(layout, SolverConfig(dt=dt, substeps=substeps, gravity=(0.0, -g)))
    solver.reset(state)

    def measure(p):
        x = p["x"][p["active"] & (p["mat"] == FLUID)]
        front = float(x[:, 0].max() + 0.5 * spacing - lo[0])
        near = x[:, 0] <= lo[0] + dx
        height = float(x[near, 1].max() + 0.5 * spacing - lo[1]) if near.any() else 0.0
        return front, height, float(np.sqrt(np.sum(p["v"] ** 2, axis=1)).max())

    t_nd = math.sqrt(2.0 * g / a)  # T = t * t_nd
    snap_at = [1.0, 2.0, 3.0, 4.0]
    snaps = {}
    ts, fronts, heights, vmax = [], [], [], []
    n_steps = int(round(duration_s / record_interval_s))
    for i in range(n_steps + 1):
        if i > 0:
            solver.step()
        p = solver.particles(0)
        f, h, v = measure(p)
        t = i * record_interval_s
        ts.append(round(t, 9)); fronts.append(f); heights.append(h); vmax.append(v)
        for T in snap_at:
            if T not in snaps and t * t_nd >= T:
                snaps[T] = _snapshot(p)
        if solver.unstable[0]:
            break
    unstable = bool(solver.unstable[0])
    speeds = _windowed_speed(ts, fronts, speed_window_s)
    max_front_speed = float(speeds.max())
    max_particle_speed = float(max(vmax))
    z_sim = {T: _interp_series(np.asarray(ts) * t_nd, np.asarray(fronts) / a, T) for T in DAM_BREAK_COMPARE_T}
    mm_t, mm_z = np.array(MARTIN_MOYCE_FRONT).T
    z_mm = {T: _interp_series(mm_t, mm_z, T) for T in DAM_BREAK_COMPARE_T}
    # late front speed in Martin & Moyce's units, from the simulated series over T in [2, 3]
    T_arr = np.asarray(ts) * t_nd
    late = (T_arr >= 2.0) & (T_arr <= 3.0)
    dzdt_sim = float(np.polyfit(T_arr[late], np.asarray(fronts)[late] / a, 1)[0]) if late.sum() > 2 else None
    mm_late = (mm_t >= 2.0) & (mm_t <= 3.0)
    dzdt_mm = float(np.polyfit(mm_t[mm_late], mm_z[mm_late], 1)[0])
    fronts_arr = np.asarray(fronts)
    max_retreat = float(np.max(np.maximum.accumulate(fronts_arr) - fronts_arr))
    tank_free_length = float(domain.interior_hi[0] - lo[0])

    comparison = {
        "max_front_speed_m_s": max_front_speed,
        "shallow_water_bound_m_s": bound,
        "front_speed_over_bound": max_front_speed / bound,
        "late_front_speed_dZ_dT_sim": dzdt_sim,
        "late_front_speed_dZ_dT_martin_moyce": dzdt_mm,
        "shallow_water_bound_dZ_dT": bound / math.sqrt(2.0 * g * a),
        "front_Z_at_T": [{"T": T, "Z_sim": z_sim[T], "Z_martin_moyce_approx": z_mm[T]} for T in DAM_BREAK_COMPARE_T],
        "note": ("Martin & Moyce values are approximate readings of their n^2 = 2, a = 2.25 in data; "
                 "inviscid simulations are known to lead the measured front at early times (gate release, "
                 "floor friction)."),
    }
    checks = {
        "front_speed_below_bound": _check(max_front_speed, bound, max_front_speed < bound,
                                          "max front speed (m/s) < shallow-water bound 2 sqrt(2 g a)"),
        "front_monotonic": _check(max_retreat, dx, max_retreat <= dx,
                                  "largest retreat of the front below its running maximum (m) <= one cell"),
        **_flow_checks(fluid, max_particle_speed, unstable),
    }
    result = {
        "case": "dam_break", "dim": 2,
        "params": {"cells_per_a": cells_per_a, "duration_s": duration_s, "a_m": a, "tank_length_a": tank_length_a,
                   "tank_height_a": tank_height_a, "density_kg_m3": rho, "sound_speed_m_s": fluid.sound_speed,
                   "bulk_modulus_pa": fluid.bulk_modulus, "viscosity_pa_s": viscosity_pa_s, "gravity_m_s2": g,
                   "record_interval_s": record_interval_s, "speed_window_s": speed_window_s, "cfl": cfl,
                   "seed": seed, "dx_m": dx, "dt_s": dt, "substeps_per_record": substeps,
                   "n_particles": int(layout.capacity), "grid": list(domain.res),
                   "tank_free_length_m": tank_free_length, "boundary": "slip"},
        "a": a, "g": g,
        "t": ts, "front": fronts, "height": heights, "max_particle_speed": vmax,
        "comparison": comparison, "checks": checks,
        "units": {"t": "s", "front": "m", "height": "m", "a": "m", "g": "m/s^2", "max_particle_speed": "m/s"},
        "_snapshots": {f"T={T:g}": s for T, s in snaps.items()},
        "_domain": {"lo": list(domain.interior_lo), "hi": list(domain.interior_hi)},
    }
    return _finish(result, t_start)


# ----------------------------------------------------------------------------------------------
# hydrostatics
# ----------------------------------------------------------------------------------------------
def hydrostatic(cells_per_depth: int = 40, dim: int = 2, depth_m: float = 0.1, width_m: float = 0.2,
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
    t_start = time.time()
    g, rho = float(gravity_m_s2), float(density_kg_m3)
    dx = depth_m / int(cells_per_depth)
    domain, fluid = _tank(dim, dx, width_m, 1.25 * depth_m, sound_speed_m_s, rho, viscosity_pa_s)
    builder = SceneBuilder(domain, fluid, rng=np.random.default_rng(seed))
    lo = np.array(domain.interior_lo)
    hi = lo + np.array([width_m, depth_m] + ([width_m] if dim == 3 else []))
    builder.add_fluid_box(lo, hi)
    layout, state = builder.build()
    spacing = builder.spacing
    # settling speeds are ~ the free fall over the compression rho g H / K of the column
    flow_speed = math.sqrt(2 * g * depth_m * rho * g * depth_m / fluid.bulk_modulus)
    dt, substeps = time_step(record_interval_s, dx, fluid.sound_speed, flow_speed, cfl)
    gravity = (0.0, -g) + ((0.0,) if dim == 3 else ())
    solver = MPMSolver(layout, SolverConfig(dt=dt, substeps=substeps, gravity=gravity))
    solver.reset(state)

    n_steps = int(round(duration_s / record_interval_s))
    settle_from = int(round((1.0 - settle_fraction) * n_steps))
    ts, ke, mass, n_active, vmax = [], [], [], [], []
    heights = []
    samples_y, samples_p = [], []
    horiz_lo = lo[[0] if dim == 2 else [0, 2]]
    horiz_hi = hi[[0] if dim == 2 else [0, 2]]
    for i in range(n_steps + 1):
        if i > 0:
            solver.step()
        p = solver.particles(0)
        ts.append(round(i * record_interval_s, 9))
        ke.append(kinetic_energy(p))
        mass.append(total_mass(p))
        n_active.append(int(p["active"].sum()))
        vmax.append(float(np.sqrt(np.sum(p["v"] ** 2, axis=1)).max()))
        if i >= settle_from:
            heights.append(free_surface_height(p, horiz_lo, horiz_hi, dx, spacing))
            sel = p["active"] & (p["mat"] == FLUID)
            samples_y.append(p["x"][sel, 1] - lo[1])
            samples_p.append(fluid.bulk_modulus * (1.0 - p["J"][sel].astype(np.float64)))
        if solver.unstable[0]:
            break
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
        "pressure_slope": _check(float(slope_rel_err), 0.1, slope_rel_err < 0.1,
                                 "relative error of the fitted -dp/dy against rho g"),
        "pressure_profile": _check(profile_err, 0.1, profile_err < 0.1,
                                   "max |p - rho g (H - y)| / (rho g H) over the fitted layers"),
        "mass_conserved": _check(mass_drift, 0.0, mass_drift == 0.0 and len(set(n_active)) == 1,
                                 "max |M(t) - M(0)| (kg), exact; active particle count constant"),
        "kinetic_energy_decays": _check(ke_final / ke_peak if ke_peak > 0 else 0.0, 0.01,
                                        ke_final < 0.01 * ke_peak, "final / peak kinetic energy"),
        **_flow_checks(fluid, max(vmax), unstable),
    }
    result = {
        "case": "hydrostatic", "dim": dim,
        "params": {"cells_per_depth": cells_per_depth, "dim": dim, "depth_m": depth_m, "width_m": width_m,
                   "duration_s": duration_s, "density_kg_m3": rho, "sound_speed_m_s": fluid.sound_speed,
                   "bulk_modulus_pa": fluid.bulk_modulus, "viscosity_pa_s": viscosity_pa_s, "gravity_m_s2": g,
                   "record_interval_s": record_interval_s, "settle_fraction": settle_fraction,
                   "exclude_cells": exclude_cells, "cfl": cfl, "seed": seed, "dx_m": dx, "dt_s": dt,
                   "substeps_per_record": substeps, "n_particles": int(layout.capacity), "grid": list(domain.res)},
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
    return _finish(result, t_start)


# ----------------------------------------------------------------------------------------------
# flotation
# ----------------------------------------------------------------------------------------------
def flotation_single_dim(dim: int = 2, density_ratios: Sequence[float] = (0.3, 0.5, 0.8), cells_per_size: int = 8,
                         duration_s: float = 2.5, size_m: float = 0.04, pool_width_size: float = 8.0,
                         pool_depth_size: float = 3.0, initial_draft_size: float = 0.5, keep_out_size: float = 2.0,
                         density_kg_m3: float = WATER_DENSITY, sound_speed_m_s: float = 30.0,
                         viscosity_pa_s: float = 1.0, gravity_m_s2: float = GRAVITY,
                         record_interval_s: float = 0.01, settle_fraction: float = 0.3, cfl: float = DEFAULT_CFL,
                         rigid_coupling: str = "shared", seed: int = 0) -> dict:
    """Flat boxes of density ``ratio * rho`` settle in a pool; one env per ratio, simulated
    together.

    The box is ``size_m`` high and ``2 size_m`` wide (``2 x 1 x 2`` in 3D), which floats
    upright for every density ratio, and is sampled at the fluid's particle spacing. It starts
    at rest, immersed to ``initial_draft_size * size_m`` in a pool of depth
    ``pool_depth_size * size_m`` (the fluid where it sits is left out), so that light boxes
    rise and heavy ones sink to their equilibrium. Measured every ``record_interval_s`` and
    averaged over the last ``settle_fraction`` of the run:

    ``draft``
        free-surface height in the outer pool (farther than ``keep_out_size * size_m`` from the
        body's centre along x (and z);
        median over one-cell strips of the highest fluid particle + half a spacing) minus the
        lowest corner of the box (from its centre of mass and rotation). Must equal
        ``ratio * size`` within one grid cell.
    ``tilt``
        angle between the box's up axis and y (rad); must stay small.

    Diagnostics per ratio: ``bottom_pressure_pa`` (mean fluid pressure ``K (1 - J)`` in the layer
    one to two cells below the box, under its central part), ``weight_per_area_pa`` (box weight /
    bottom area: the pressure that would carry it) and ``hydrostatic_bottom_pa`` (``rho g`` x the
    depth of that layer below the outer free surface), ``fluid_in_body`` (fluid particles inside
    the box, shrunk by a quarter spacing: fluid that leaked into the solid) and
    ``leaked_fluid_draft`` (m: the extra draft that the weight of that fluid would explain).
    """
    t_start = time.time()
    g, rho = float(gravity_m_s2), float(density_kg_m3)
    ratios = [float(r) for r in density_ratios]
    dx = size_m / int(cells_per_size)
    width = pool_width_size * size_m
    depth = pool_depth_size * size_m
    domain, fluid = _tank(dim, dx, width, (pool_depth_size + 2.0) * size_m, sound_speed_m_s, rho, viscosity_pa_s)
    lo = np.array(domain.interior_lo)
    half = np.array([size_m, 0.5 * size_m] + ([size_m] if dim == 3 else []))  # half extents (m)
    pool = np.array([width, depth] + ([width] if dim == 3 else []))
    centre = lo + 0.5 * pool
    centre[1] = lo[1] + depth - initial_draft_size * size_m + half[1]

    layout, states, spacing = _body_in_pool_envs(domain, fluid, geometry.Box(tuple(half)), centre,
                                                 [r * rho for r in ratios], lo, lo + pool, seed)
    flow_speed = math.sqrt(2 * g * size_m)
    dt, substeps = time_step(record_interval_s, dx, fluid.sound_speed, flow_speed, cfl)
    gravity = (0.0, -g) + ((0.0,) if dim == 3 else ())
    solver = MPMSolver(layout, SolverConfig(dt=dt, substeps=substeps, gravity=gravity, rigid_coupling=rigid_coupling),
                       num_envs=len(ratios))
    solver.reset(states)
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * dim, indexing="ij")).reshape(dim, -1).T * half
    horiz = [0] if dim == 2 else [0, 2]
    keep_out = keep_out_size * size_m  # free surface measured farther than this from the body's centre
    n_steps = int(round(duration_s / record_interval_s))
    settle_from = int(round((1.0 - settle_fraction) * n_steps))
    ts = []
    keys = ("draft", "tilt", "surface", "bottom", "fluid_in_body", "bottom_pressure")
    series = {k: {key: [] for key in keys} for k in range(len(ratios))}
    vmax, snaps = [], {}
    for i in range(n_steps + 1):
        if i > 0:
            solver.step()
        ts.append(round(i * record_interval_s, 9))
        bs = solver.body_state()
        vm = 0.0
        for k, p in enumerate(_env_particles(solver)):
            vm = max(vm, float(np.sqrt(np.sum(p["v"] ** 2, axis=1)).max()))
            c, rot = bs["position"][k, 0].astype(np.float64), bs["rotation"][k, 0].astype(np.float64)
            bottom = float(c[1] + (corners @ rot.T)[:, 1].min())
            sel = p["active"] & (p["mat"] == FLUID)
            x = p["x"][sel].astype(np.float64)
            far = np.max(np.abs(x[:, horiz] - c[horiz]), axis=1) >= keep_out
            q = {"x": x[far], "active": np.ones(int(far.sum()), bool), "mat": np.full(int(far.sum()), FLUID)}
            surface = free_surface_height(q, lo[horiz], np.array(domain.interior_hi)[horiz], dx, spacing)
            local = (x - c) @ rot  # fluid positions in the body frame
            inside = int(np.sum(np.all(np.abs(local) < half - 0.25 * spacing, axis=1)))
            layer = (np.all(np.abs(local[:, horiz]) < half[horiz] - 2 * dx, axis=1)
                     & (x[:, 1] < bottom - dx) & (x[:, 1] > bottom - 2 * dx))
            pb = float(np.mean(fluid.bulk_modulus * (1.0 - p["J"][sel][layer]))) if layer.any() else float("nan")
            s = series[k]
            s["draft"].append(surface - bottom); s["tilt"].append(_tilt(rot)); s["surface"].append(surface - lo[1])
            s["bottom"].append(bottom - lo[1]); s["fluid_in_body"].append(inside); s["bottom_pressure"].append(pb)
            if i == n_steps:
                snaps[f"ratio={ratios[k]:g}"] = _snapshot(p, every=1 if dim == 2 else 4)
        vmax.append(vm)
        if solver.unstable.any():
            break
    unstable = bool(solver.unstable.any())
    cases = []
    for k, r in enumerate(ratios):
        s = series[k]
        d = np.asarray(s["draft"][settle_from:])
        tilt = np.asarray(s["tilt"])
        expected = r * size_m
        pb = float(np.nanmean(s["bottom_pressure"][settle_from:]))
        cases.append({
            "dim": dim, "density_ratio": r, "size": size_m, "draft": float(d.mean()), "draft_std": float(d.std()),
            "expected_draft": expected, "draft_error": float(d.mean() - expected),
            "draft_error_cells": float((d.mean() - expected) / dx), "draft_over_expected": float(d.mean() / expected),
            "dx": dx, "tilt_final_rad": float(tilt[-1]), "tilt_max_settled_rad": float(tilt[settle_from:].max()),
            "tilt_max_rad": float(tilt.max()),
            "bottom_pressure_pa": pb, "weight_per_area_pa": r * rho * g * size_m,
            "hydrostatic_bottom_pa": rho * g * (float(d.mean()) + 1.5 * dx),
            "fluid_in_body_final": int(s["fluid_in_body"][-1]),
            "leaked_fluid_draft": float(np.mean(s["fluid_in_body"][settle_from:]) * spacing**dim
                                        / np.prod(2 * half[horiz])),
            "body_particles": int(layout.bodies[0].n_particles),
            "series": {key: [float(v) for v in val] for key, val in s.items()},
        })
    worst = max(abs(c["draft_error"]) for c in cases)
    worst_tilt = max(c["tilt_max_settled_rad"] for c in cases)
    checks = {
        f"draft_within_one_cell_{dim}d": _check(worst / dx, 1.0, worst < dx,
                                               "max |draft - ratio*size| in cells (< 1)"),
        f"upright_{dim}d": _check(worst_tilt, 0.1, worst_tilt < 0.1, "max tilt after settling (rad)"),
        **_flow_checks(fluid, max(vmax), unstable, f"_{dim}d"),
    }
    result = {
        "case": "flotation", "dim": dim,
        "params": {"dim": dim, "density_ratios": ratios, "cells_per_size": cells_per_size, "duration_s": duration_s,
                   "size_m": size_m, "pool_width_size": pool_width_size, "pool_depth_size": pool_depth_size,
                   "initial_draft_size": initial_draft_size, "keep_out_size": keep_out_size, "density_kg_m3": rho,
                   "sound_speed_m_s": fluid.sound_speed, "bulk_modulus_pa": fluid.bulk_modulus,
                   "viscosity_pa_s": viscosity_pa_s, "gravity_m_s2": g, "record_interval_s": record_interval_s,
                   "settle_fraction": settle_fraction, "cfl": cfl, "seed": seed, "dx_m": dx, "dt_s": dt,
                   "substeps_per_record": substeps, "n_particles": int(layout.capacity),
                   "n_body_particles": int(layout.n_body_particles), "grid": list(domain.res)},
        "t": ts, "cases": cases, "max_particle_speed": vmax, "checks": checks,
        "_snapshots": snaps,
        "_domain": {"lo": list(domain.interior_lo), "hi": list(domain.interior_hi)},
    }
    return _finish(result, t_start)


def flotation(dims: Sequence[int] = (2, 3), density_ratios: Sequence[float] = (0.3, 0.5, 0.8),
              cells_per_size: int = 8, duration_s: float = 2.5, sound_speed_m_s: float = 30.0,
              cells_per_size_3d: int = 4, duration_3d_s: float = 2.0, sound_speed_3d_m_s: float = 20.0,
              pool_width_size: float = 8.0, pool_width_size_3d: float = 6.0, size_m: float = 0.04,
              viscosity_pa_s: float = 1.0, rigid_coupling: str = "shared", seed: int = 0) -> dict:
    """Flotation in every dimension of ``dims`` (see :func:`flotation_single_dim`), with the
    rigid-fluid coupling ``rigid_coupling`` (``SolverConfig.rigid_coupling``); the 3D run
    uses the ``*_3d`` settings (a smaller pool and grid: 3D costs ~ cells^4). The result lists one
    entry per (dim, ratio) in ``cases`` with ``density_ratio``, ``size`` (m) and ``draft`` (m),
    and the same values as parallel lists at the top level."""
    t_start = time.time()
    runs = []
    for dim in dims:
        three = int(dim) == 3
        runs.append(flotation_single_dim(
            dim=int(dim), density_ratios=density_ratios,
            cells_per_size=cells_per_size_3d if three else cells_per_size,
            duration_s=duration_3d_s if three else duration_s,
            sound_speed_m_s=sound_speed_3d_m_s if three else sound_speed_m_s,
            pool_width_size=pool_width_size_3d if three else pool_width_size,
            size_m=size_m, viscosity_pa_s=viscosity_pa_s, rigid_coupling=rigid_coupling, seed=seed))
    cases = [c for r in runs for c in r["cases"]]
    checks = {k: v for r in runs for k, v in r["checks"].items()}
    result = {
        "case": "flotation",
        "params": {"dims": [int(d) for d in dims], "density_ratios": [float(r) for r in density_ratios],
                   "cells_per_size": cells_per_size, "duration_s": duration_s, "sound_speed_m_s": sound_speed_m_s,
                   "cells_per_size_3d": cells_per_size_3d, "duration_3d_s": duration_3d_s,
                   "sound_speed_3d_m_s": sound_speed_3d_m_s, "pool_width_size": pool_width_size,
                   "pool_width_size_3d": pool_width_size_3d, "size_m": size_m, "viscosity_pa_s": viscosity_pa_s,
                   "rigid_coupling": rigid_coupling, "seed": seed},
        "runs": [{k: v for k, v in r.items() if k not in ("cases", "checks")} for r in runs],
        "cases": cases,
        "dim": [c["dim"] for c in cases], "density_ratio": [c["density_ratio"] for c in cases],
        "size": [c["size"] for c in cases], "draft": [c["draft"] for c in cases],
        "checks": checks,
        "units": {"size": "m (body height; width = 2 x size)", "draft": "m", "t": "s", "tilt": "rad"},
    }
    return _finish(result, t_start)


# ----------------------------------------------------------------------------------------------
# rigidity
# ----------------------------------------------------------------------------------------------
def rigidity_single_dim(dim: int = 2, cells_per_size: int = 8, duration_s: float = 0.4, size_m: float = 0.05,
                        angular_speed_rad_s: float = 30.0, density_ratio: float = 8.0,
                        pool_width_size: float = 6.0, pool_depth_size: float = 3.5,
                        density_kg_m3: float = WATER_DENSITY, sound_speed_m_s: float = 25.0,
                        viscosity_pa_s: float = WATER_VISCOSITY, gravity_m_s2: float = GRAVITY,
                        record_interval_s: float = 0.005, min_rotation_rad: float = 0.5,
                        cfl: float = DEFAULT_CFL, seed: int = 0) -> dict:
    """A heavy cross (arms ``size_m`` long, ``0.4 size_m`` thick; ``density_ratio`` x the fluid's
    density) starts fully submerged at the centre of a pool, spinning at ``angular_speed_rad_s``
    (2D: about z; 3D: about an oblique axis), and tumbles while it sinks: the fluid brakes the
    spin within a fraction of a second, which loads the body with large torques. Every
    ``record_interval_s`` all pairwise distances of its particles are compared with their
    initial values (max relative error must stay < 1e-3); the rotation the body accumulates
    (integrated |omega| dt) must exceed ``min_rotation_rad`` and its largest angle from the
    initial orientation is recorded."""
    t_start = time.time()
    g, rho = float(gravity_m_s2), float(density_kg_m3)
    dx = size_m / int(cells_per_size)
    width = pool_width_size * size_m
    depth = pool_depth_size * size_m
    domain, fluid = _tank(dim, dx, width, (pool_depth_size + 0.5) * size_m, sound_speed_m_s, rho, viscosity_pa_s)
    builder = SceneBuilder(domain, fluid, rng=np.random.default_rng(seed))
    spacing = builder.spacing
    lo = np.array(domain.interior_lo)
    pool = np.array([width, depth] + ([width] if dim == 3 else []))
    centre = lo + 0.5 * pool
    rotation = geometry.rotation_2d(0.3) if dim == 2 else geometry.rotation_3d((1.0, 1.0, 0.0), 0.4)
    shape = geometry.Cross(arm=size_m, width=0.4 * size_m)
    body = geometry.sample_shape(shape, centre, spacing, dim, rotation=rotation)
    axis = np.array([0.3, 0.5, 1.0])
    omega = angular_speed_rad_s if dim == 2 else angular_speed_rad_s * axis / np.linalg.norm(axis)
    builder.add_body(body, density=density_ratio * rho, angular_velocity=omega)
    pts = geometry.jittered_lattice(lo, lo + pool, spacing, np.random.default_rng(seed + 1), 1.0)
    builder.add_fluid(pts[~shape.contains((pts - centre) @ rotation)])  # fluid around the body only
    layout, state = builder.build()
    n_body = layout.bodies[0].n_particles
    start = layout.body_offsets[0]
    tip_speed = angular_speed_rad_s * size_m
    dt, substeps = time_step(record_interval_s, dx, fluid.sound_speed, tip_speed, cfl)
    gravity = (0.0, -g) + ((0.0,) if dim == 3 else ())
    solver = MPMSolver(layout, SolverConfig(dt=dt, substeps=substeps, gravity=gravity))
    solver.reset(state)

    iu = np.triu_indices(n_body, k=1)

    def pair_distances(x):
        diff = x.astype(np.float64)[iu[0]] - x.astype(np.float64)[iu[1]]
        return np.sqrt(np.sum(diff * diff, axis=1))

    d0 = pair_distances(solver.particles(0)["x"][start:start + n_body])
    r0 = solver.body_state()["rotation"][0, 0].astype(np.float64)
    n_steps = int(round(duration_s / record_interval_s))
    ts, err, turned, angle_from_start, omega_norm, vmax = [], [], [], [], [], []
    accumulated = 0.0
    for i in range(n_steps + 1):
        if i > 0:
            solver.step()
        p = solver.particles(0)
        bs = solver.body_state()
        d = pair_distances(p["x"][start:start + n_body])
        w = float(np.linalg.norm(bs["angular_velocity"][0, 0]))
        if i > 0:
            accumulated += 0.5 * (w + omega_norm[-1]) * record_interval_s
        ts.append(round(i * record_interval_s, 9))
        err.append(float(np.max(np.abs(d - d0) / d0)))
        omega_norm.append(w)
        turned.append(accumulated)
        r = bs["rotation"][0, 0].astype(np.float64)
        angle_from_start.append(_rotation_angle(r @ r0.T))
        vmax.append(float(np.sqrt(np.sum(p["v"] ** 2, axis=1)).max()))
        if solver.unstable[0]:
            break
    unstable = bool(solver.unstable[0])
    max_err = float(max(err))
    checks = {
        f"rigid_{dim}d": _check(max_err, 1e-3, max_err < 1e-3, "max relative pairwise distance error"),
        f"rotated_{dim}d": _check(accumulated, min_rotation_rad, accumulated > min_rotation_rad,
                                  "accumulated rotation in the fluid (rad): the body really tumbled"),
        **_flow_checks(fluid, max(vmax), unstable, f"_{dim}d"),
    }
    result = {
        "case": "rigidity", "dim": dim,
        "params": {"dim": dim, "cells_per_size": cells_per_size, "duration_s": duration_s, "size_m": size_m,
                   "shape": "cross", "angular_speed_rad_s": angular_speed_rad_s, "density_ratio": density_ratio,
                   "pool_width_size": pool_width_size, "pool_depth_size": pool_depth_size, "density_kg_m3": rho,
                   "sound_speed_m_s": fluid.sound_speed, "bulk_modulus_pa": fluid.bulk_modulus,
                   "viscosity_pa_s": viscosity_pa_s, "gravity_m_s2": g, "record_interval_s": record_interval_s,
                   "min_rotation_rad": min_rotation_rad, "cfl": cfl, "seed": seed, "dx_m": dx, "dt_s": dt,
                   "substeps_per_record": substeps, "n_particles": int(layout.capacity),
                   "n_body_particles": int(n_body), "n_pairs": int(len(d0)), "grid": list(domain.res)},
        "t": ts, "max_rel_distance_error": err, "accumulated_rotation_rad": turned,
        "angle_from_initial_rad": angle_from_start, "angular_speed_rad_s": omega_norm,
        "max_particle_speed": vmax,
        "max_error": max_err, "total_rotation_rad": accumulated,
        "max_angle_from_initial_rad": float(max(angle_from_start)),
        "checks": checks,
        "units": {"t": "s", "max_rel_distance_error": "1", "accumulated_rotation_rad": "rad",
                  "angular_speed_rad_s": "rad/s", "max_particle_speed": "m/s"},
    }
    return _finish(result, t_start)


def rigidity(dims: Sequence[int] = (2, 3), cells_per_size: int = 8, duration_s: float = 0.4,
             cells_per_size_3d: int = 4, duration_3d_s: float = 0.3, pool_width_size_3d: float = 4.0,
             angular_speed_rad_s: float = 30.0, density_ratio: float = 8.0, sound_speed_m_s: float = 25.0,
             min_rotation_rad: float = 0.5, seed: int = 0) -> dict:
    """Rigidity in every dimension of ``dims`` (see :func:`rigidity_single_dim`); the 3D run uses
    the ``*_3d`` settings."""
    t_start = time.time()
    runs = []
    for d in dims:
        three = int(d) == 3
        runs.append(rigidity_single_dim(
            dim=int(d), cells_per_size=cells_per_size_3d if three else cells_per_size,
            duration_s=duration_3d_s if three else duration_s,
            pool_width_size=pool_width_size_3d if three else 6.0, angular_speed_rad_s=angular_speed_rad_s,
            density_ratio=density_ratio, sound_speed_m_s=sound_speed_m_s, min_rotation_rad=min_rotation_rad,
            seed=seed))
    result = {
        "case": "rigidity",
        "params": {"dims": [int(d) for d in dims], "cells_per_size": cells_per_size, "duration_s": duration_s,
                   "cells_per_size_3d": cells_per_size_3d, "duration_3d_s": duration_3d_s,
                   "pool_width_size_3d": pool_width_size_3d, "angular_speed_rad_s": angular_speed_rad_s,
                   "density_ratio": density_ratio, "sound_speed_m_s": sound_speed_m_s,
                   "min_rotation_rad": min_rotation_rad, "seed": seed},
        "runs": runs,
        "max_error": max(r["max_error"] for r in runs),
        "checks": {k: v for r in runs for k, v in r["checks"].items()},
        "units": {"t": "s", "max_rel_distance_error": "1", "rotation": "rad"},
    }
    return _finish(result, t_start)


# ----------------------------------------------------------------------------------------------
# buoyant rise
# ----------------------------------------------------------------------------------------------
def ideal_rise(t, ratio: float, radius_m: float, gravity_m_s2: float, drag_coefficient: float = 1.0) -> tuple:
    """Ideal rise of a 2D cylinder from rest, ``(a0, v_t, y(t) - y(0))``: added-mass coefficient 1
    gives ``(rho_b + rho_f) dv/dt = (rho_f - rho_b) g - rho_f C_d v|v| / (pi r)``, so that
    ``a0 = g (1 - ratio) / (1 + ratio)``, ``v_t = sqrt(pi r g (1 - ratio) / C_d)`` (signed: < 0 for a
    sinking ball), ``v = v_t tanh(a0 t / v_t)`` and ``y - y0 = (v_t^2 / a0) ln cosh(a0 t / v_t)``."""
    g, t = float(gravity_m_s2), np.asarray(t, dtype=np.float64)
    a0 = g * (1.0 - ratio) / (1.0 + ratio)
    v_t = math.copysign(math.sqrt(math.pi * radius_m * g * abs(1.0 - ratio) / drag_coefficient), 1.0 - ratio)
    if v_t == 0.0:
        return a0, v_t, np.zeros_like(t)
    return a0, v_t, v_t**2 / a0 * np.log(np.cosh(a0 * t / v_t))


def buoyant_rise(resolutions: Sequence[int] = (64, 128), density_ratios: Sequence[float] = (0.16, 0.56, 0.875),
                 radius_m: float = 0.02, depth_m: float = 0.25, fluid_density_kg_m3: float = 3.2,
                 bulk_modulus: float = 1400.0, gravity_m_s2: float = 60.0, duration_s: float = 0.4,
                 record_interval_s: float = 0.008, rise_window_s: float = 0.2, accel_window_s: float = 0.04,
                 tank_m: float = 1.0, surface_height_m: float = 0.5, viscosity_pa_s: float = 0.0,
                 max_grid_speed_m_s: float = 10.0, dt_at_res64_s: float = 4.0e-4, drag_coefficient: float = 1.0,
                 resolution_ratio: float = 0.56, couplings: Sequence[str] = ("shared", "two_phase"),
                 seed: int = 0) -> dict:
    """A light rigid ball rises from rest through still fluid, against the ideal inviscid estimate,
    for each rigid-fluid coupling in ``couplings`` (``SolverConfig.rigid_coupling``) and grid
    resolution in ``resolutions`` (2D).

    The scene is the scoop task's: a ``tank_m`` square tank (slip walls, :data:`BOUNDARY_CELLS`
    walls) of ``resolutions[i]`` cells per side, fluid of ``fluid_density_kg_m3`` (kg/m^2),
    ``bulk_modulus`` (Pa) and ``viscosity_pa_s`` up to ``y = surface_height_m`` (domain
    coordinates), gravity ``gravity_m_s2``, grid speeds clamped to ``max_grid_speed_m_s`` and
    ``dt = dt_at_res64_s * 64 / res``. A shape-matched ball of ``radius_m`` starts at rest
    ``depth_m`` below the surface at mid width; one env per density ratio, simulated together. Its
    particles stand for the volume of the fluid left out where it sits (``ball_area_m2``), so
    that its mass is exactly ``ratio x`` that fluid's mass: at 1-3 cells per radius the ball's
    lattice count and the jittered fluid count in the disc differ by up to 20%, which would
    otherwise shift the effective ratio (0.875 -> 0.97 in one env at res 64). Its centre height is recorded every ``record_interval_s``; per
    (resolution, ratio):

    ``rise_m``
        height gained relative to the far-field fluid (``rise_series_m``: centre height minus its
        start minus the mean height shift ``fluid_shift_m`` of the fluid at the ball's starting
        height farther than ``tank_m / 4`` along x) by ``duration_s`` or by the first record where
        the centre is within one radius of the initial surface height (the ball's top reached the
        surface), whichever first. The pool starts uncompressed (J = 1), settles by ~``rho g H / K``
        (~6% of its depth here) and rings acoustically (inviscid: undamped), which moves every ball
        by 1-2 cm; the difference removes that (``rise_absolute_m`` keeps it);
    ``mean_rise_speed_m_s``
        that relative rise at ``t_w = min(rise_window_s, that time)``, over ``t_w``;
    ``initial_acceleration_m_s2``
        twice the quadratic coefficient of a least-squares fit of the relative rise over the
        first ``accel_window_s``;

    compared with the ideal 2D cylinder of added-mass coefficient 1 (:func:`ideal_rise`):
    ``a0 = g (rho_f - rho_b) / (rho_b + rho_f)`` and the drag-limited terminal speed
    ``v_t = sqrt(pi r g (rho_f - rho_b) / (C_d rho_f))`` with ``C_d = drag_coefficient = 1``, an
    order-of-magnitude reference, not an exact law (``speed_over_terminal``, ``accel_over_ideal``).

    This documents a fidelity limit of the single-velocity-field (``shared``) coupling: a ball only
    1-3 cells in radius drags a halo of fluid nodes with it and rises far slower than physics
    says (almost like a tracer); the rise speeds up as the grid gets finer. ``two_phase`` gives
    the ball its own momentum and rises about twice as fast. The checks are invariants, not the
    fidelity target, per coupling: lighter balls rise faster at every resolution, every ball
    lighter than the fluid rises, every env stays finite; with ``shared``, the finest grid gives
    a faster rise than the coarsest for the ratio nearest ``resolution_ratio``; and
    ``two_phase`` rises faster than ``shared`` at every resolution for that ratio.
    """
    t_start = time.time()
    g, rho, r_b = float(gravity_m_s2), float(fluid_density_kg_m3), float(radius_m)
    ratios = [float(r) for r in density_ratios]
    n_steps = int(round(duration_s / record_interval_s))
    t = np.arange(n_steps + 1) * record_interval_s
    n_fit = max(3, int(round(accel_window_s / record_interval_s)) + 1)
    i_window = max(1, int(round(rise_window_s / record_interval_s)))
    fluid = FluidMaterial(density=rho, bulk_modulus=float(bulk_modulus), viscosity=float(viscosity_pa_s))
    centre = np.array([0.5 * tank_m, surface_height_m - depth_m])
    top = surface_height_m - r_b  # the centre height at which the ball's top meets the initial surface
    runs, cases, checks = [], [], {}
    for coupling, res in itertools.product(couplings, [int(n) for n in resolutions]):
        tag = f"{coupling}_res{res}"
        dx = tank_m / res
        domain = Domain((tank_m, tank_m), dx=dx, boundary="slip", boundary_cells=BOUNDARY_CELLS)
        lo = np.array(domain.interior_lo)
        layout, states, spacing = _body_in_pool_envs(domain, fluid, geometry.Ball(r_b), centre,
                                                     [r * rho for r in ratios], lo,
                                                     [domain.interior_hi[0], surface_height_m], seed,
                                                     displaced_volume=True)
        substeps = max(1, int(round(record_interval_s * res / (64 * dt_at_res64_s))))
        dt = record_interval_s / substeps
        config = SolverConfig(dt=dt, substeps=substeps, gravity=(0.0, -g), max_grid_speed=max_grid_speed_m_s,
                              rigid_coupling=coupling)
        solver = MPMSolver(layout, config, num_envs=len(ratios))
        solver.reset(states)
        y = np.full((n_steps + 1, len(ratios)), np.nan)  # ball centre heights (m)
        shift = np.full_like(y, np.nan)  # mean height of the far-field fluid band (m)
        vmax, bands = [], None
        for i in range(n_steps + 1):
            if i > 0:
                solver.step()
            y[i] = solver.body_state()["position"][:, 0, 1]
            ps = _env_particles(solver)
            if bands is None:  # fluid at the ball's starting height, farther than tank_m / 4 along x
                bands = [(p["mat"] == FLUID) & p["active"] & (np.abs(p["x"][:, 1] - centre[1]) < spacing)
                         & (np.abs(p["x"][:, 0] - centre[0]) > 0.25 * tank_m) for p in ps]
            shift[i] = [p["x"][b, 1].mean() for p, b in zip(ps, bands)]
            vmax.append(max(float(np.sqrt(np.sum(p["v"] ** 2, axis=1)).max()) for p in ps))
            if solver.unstable.all():
                y[i + 1:], shift[i + 1:] = y[i], shift[i]  # unstable envs are frozen
                break
        shift -= shift[0]
        rel = y - y[0] - shift  # rise relative to the far-field fluid, which settles and rings
        unstable = solver.unstable | ~np.all(np.isfinite(rel), axis=0)
        run_cases = []
        for k, ratio in enumerate(ratios):
            yk, rk = y[:, k], rel[:, k]
            at_top = np.flatnonzero(yk >= top)
            i_end = int(at_top[0]) if len(at_top) else n_steps
            i_w = min(i_window, i_end)
            speed = float(rk[i_w] / t[i_w])
            fit = np.isfinite(rk[:n_fit]).all()
            accel = float(2.0 * np.polyfit(t[:n_fit], rk[:n_fit], 2)[0]) if fit else float("nan")
            a0, v_t, _ = ideal_rise(0.0, ratio, r_b, g, drag_coefficient)
            run_cases.append({
                "coupling": coupling, "resolution": res, "density_ratio": ratio, "dx_m": dx, "cells_per_radius": r_b / dx,
                "ball_area_m2": float(states[k].volume[:layout.n_body_particles].astype(np.float64).sum()),
                "rise_m": float(rk[i_end]), "rise_absolute_m": float(yk[i_end] - yk[0]),
                "rise_end_s": float(t[i_end]), "reached_surface": bool(len(at_top)),
                "mean_rise_speed_m_s": speed, "initial_acceleration_m_s2": accel,
                "ideal_initial_acceleration_m_s2": a0, "terminal_speed_m_s": v_t,
                "speed_over_terminal": speed / v_t if v_t else None, "accel_over_ideal": accel / a0 if a0 else None,
                "unstable": bool(unstable[k]), "y_m": yk.tolist(), "fluid_shift_m": shift[:, k].tolist(),
                "rise_series_m": rk.tolist(),
            })
        cases += run_cases
        runs.append({"coupling": coupling, "resolution": res, "dx_m": dx, "dt_s": dt, "substeps_per_record": substeps,
                     "grid": list(domain.res), "n_particles": int(layout.capacity),
                     "n_body_particles": int(layout.n_body_particles), "cells_per_radius": r_b / dx,
                     "max_particle_speed": vmax, "sound_speed_m_s": fluid.sound_speed})
        by_ratio = sorted(run_cases, key=lambda c: c["density_ratio"])
        gaps = [a["mean_rise_speed_m_s"] - b["mean_rise_speed_m_s"] for a, b in zip(by_ratio, by_ratio[1:])]
        checks[f"lighter_rises_faster_{tag}"] = _check(
            min(gaps) if gaps else 0.0, 0.0, all(d > 0 for d in gaps),
            "min over neighbouring density ratios of the lighter ball's mean rise speed minus the heavier's (m/s)")
        light = [c["rise_m"] for c in run_cases if c["density_ratio"] < 1.0]
        if light:
            checks[f"light_balls_rise_{tag}"] = _check(min(light), 0.0, min(light) > 0,
                                                          "smallest rise (m) of the balls lighter than the fluid")
        checks[f"stable_{tag}"] = _check(bool(unstable.any()), False, not unstable.any(),
                                            "every env stayed finite")
    light = [r for r in ratios if r < 1.0]
    ref = min(light, key=lambda r: abs(r - resolution_ratio)) if light else None
    speed = {(c["coupling"], c["resolution"]): c["mean_rise_speed_m_s"] for c in cases if c["density_ratio"] == ref}
    lo_res, hi_res = min(int(n) for n in resolutions), max(int(n) for n in resolutions)
    if ref is not None and hi_res > lo_res and "shared" in couplings:
        # shared only: its halo error shrinks with the grid; two_phase is not monotonic below
        # ~1.3 cells per radius (measured: ratio 0.56 rises faster at res 48 than at 64)
        hi, lo_ = speed["shared", hi_res], speed["shared", lo_res]
        checks["finer_grid_rises_faster_shared"] = _check(
            hi / lo_ if lo_ else float("inf"), 1.0, hi > lo_,
            f"shared: mean rise speed at res {hi_res} / at res {lo_res}, density ratio {ref:g}")
    if ref is not None and {"shared", "two_phase"} <= set(couplings):
        for res in [int(n) for n in resolutions]:
            two, one = speed["two_phase", res], speed["shared", res]
            checks[f"two_phase_rises_faster_res{res}"] = _check(
                two / one if one else float("inf"), 1.0, two > one,
                f"mean rise speed two_phase / shared at res {res}, density ratio {ref:g}")
    result = {
        "case": "buoyant_rise", "dim": 2,
        "params": {"resolutions": [int(n) for n in resolutions], "density_ratios": ratios, "radius_m": r_b,
                   "depth_m": depth_m, "fluid_density_kg_m3": rho, "bulk_modulus": bulk_modulus,
                   "sound_speed_m_s": fluid.sound_speed, "gravity_m_s2": g, "duration_s": duration_s,
                   "record_interval_s": record_interval_s, "rise_window_s": rise_window_s,
                   "accel_window_s": accel_window_s, "tank_m": tank_m, "surface_height_m": surface_height_m,
                   "viscosity_pa_s": viscosity_pa_s, "max_grid_speed_m_s": max_grid_speed_m_s,
                   "dt_at_res64_s": dt_at_res64_s, "drag_coefficient": drag_coefficient,
                   "resolution_ratio": resolution_ratio, "couplings": list(couplings), "seed": seed,
                   "boundary": "slip"},
        "t": t.tolist(), "runs": runs, "cases": cases, "checks": checks,
        "units": {"t": "s", "y_m": "m (ball centre height, domain coordinates)", "rise_m": "m",
                  "mean_rise_speed_m_s": "m/s", "initial_acceleration_m_s2": "m/s^2", "cells_per_radius": "1"},
    }
    return _finish(result, t_start)


CASES: Dict[str, Callable[..., dict]] = {
    "dam_break": dam_break,
    "hydrostatic": hydrostatic,
    "flotation": flotation,
    "rigidity": rigidity,
    "buoyant_rise": buoyant_rise,
}


# ----------------------------------------------------------------------------------------------
# output
# ----------------------------------------------------------------------------------------------
JSON_DIGITS = 7  #: significant digits of floats in the JSON output (float32 simulation data)


def to_json(result):
    """A copy of ``result`` without private (``"_"``) keys, NumPy types turned into Python ones,
    floats rounded to :data:`JSON_DIGITS` significant digits and non-finite ones as None."""
    if isinstance(result, dict):
        return {str(k): to_json(v) for k, v in result.items() if not str(k).startswith("_")}
    if isinstance(result, (list, tuple)):
        return [to_json(v) for v in result]
    if isinstance(result, np.ndarray):
        return to_json(result.tolist())
    if isinstance(result, (np.bool_,)):
        return bool(result)
    if isinstance(result, np.integer):
        return int(result)
    if isinstance(result, (float, np.floating)):
        x = float(result)
        return float(f"{x:.{JSON_DIGITS}g}") if math.isfinite(x) else None
    return result


def summary_lines(name: str, result: dict) -> list:
    """Short human-readable summary of a result and its checks."""
    lines = []
    if name == "dam_break":
        c = result["comparison"]
        lines.append(f"dam_break: max front speed {c['max_front_speed_m_s']:.2f} m/s "
                     f"{'<' if c['max_front_speed_m_s'] < c['shallow_water_bound_m_s'] else '>='} "
                     f"shallow-water bound {c['shallow_water_bound_m_s']:.2f} m/s")
        for e in c["front_Z_at_T"]:
            zs = "n/a" if e["Z_sim"] is None else f"{e['Z_sim']:.2f}"
            zm = "n/a" if e["Z_martin_moyce_approx"] is None else f"{e['Z_martin_moyce_approx']:.2f}"
            lines.append(f"dam_break: front Z = x/a at T = {e['T']:g}: {zs} (Martin & Moyce ~{zm})")
        if c["late_front_speed_dZ_dT_sim"] is not None:
            lines.append(f"dam_break: front speed dZ/dT over T in [2, 3]: {c['late_front_speed_dZ_dT_sim']:.2f} "
                         f"(Martin & Moyce ~{c['late_front_speed_dZ_dT_martin_moyce']:.2f}, bound "
                         f"{c['shallow_water_bound_dZ_dT']:.2f})")
    elif name == "hydrostatic":
        f = result["fit"]
        lines.append(f"hydrostatic: -dp/dy = {-f['slope_pa_per_m']:.1f} Pa/m vs rho g = "
                     f"{-f['expected_slope_pa_per_m']:.1f}"
                     f" Pa/m (relative error {f['slope_rel_error']:.3%}); max profile error "
                     f"{f['max_profile_error_rel']:.3%} of rho g H")
        ke_ratio = result["kinetic_energy_final"] / max(result["kinetic_energy_peak"], 1e-300)
        lines.append(f"hydrostatic: mass drift {result['mass_max_abs_drift_kg']:.3g} kg of "
                     f"{result['mass_initial_kg']:.6g}; KE final/peak {ke_ratio:.2e}")
        vol = result.get("volume")
        if vol:
            lines.append(f"hydrostatic: surface {vol['measured_surface_m'] * 1e3:.2f} mm (from sum(vol J): "
                         f"{vol['surface_from_J_m'] * 1e3:.2f} mm, initial {vol['initial_depth_m'] * 1e3:.2f} mm); "
                         f"floor layer holds {vol['particles_in_floor_layer_final']} particles vs "
                         f"{vol['particles_in_mid_depth_layer_final']} at mid depth")
    elif name == "flotation":
        for c in result["cases"]:
            lines.append(f"flotation {c['dim']}D ratio {c['density_ratio']:.2f}: draft {c['draft'] * 1e3:.2f} mm vs "
                         f"ratio*size {c['expected_draft'] * 1e3:.2f} mm ({c['draft_error_cells']:+.2f} cells), "
                         f"max settled tilt {math.degrees(c['tilt_max_settled_rad']):.2f} deg")
    elif name == "rigidity":
        for r in result["runs"]:
            lines.append(f"rigidity {r['dim']}D: max relative pairwise distance error {r['max_error']:.2e} while "
                         f"turning {r['total_rotation_rad']:.1f} rad "
                         f"(max {math.degrees(r['max_angle_from_initial_rad']):.0f}"
                         f" deg from the start)")
    elif name == "buoyant_rise":
        for c in result["cases"]:
            sv = "n/a" if c["speed_over_terminal"] is None else f"{c['speed_over_terminal']:.2f}"
            av = "n/a" if c["accel_over_ideal"] is None else f"{c['accel_over_ideal']:.2f}"
            lines.append(f"buoyant_rise {c['coupling']} res {c['resolution']} ratio {c['density_ratio']:g}: "
                         f"{c['cells_per_radius']:.2f} cells/radius, rise {c['rise_m'] * 1e3:+.0f} mm by "
                         f"{c['rise_end_s']:.2f} s; mean rise speed {c['mean_rise_speed_m_s']:+.3f} m/s = {sv} v_t "
                         f"({c['terminal_speed_m_s']:+.2f} m/s); initial accel {c['initial_acceleration_m_s2']:+.1f}"
                         f" m/s^2 = {av} a0 ({c['ideal_initial_acceleration_m_s2']:+.1f} m/s^2)")
    for key, c in result.get("checks", {}).items():
        v = c["value"]
        vs = f"{v:.4g}" if isinstance(v, float) else str(v)
        lines.append(f"  [{'PASS' if c['passed'] else 'FAIL'}] {key}: {vs} (limit {c['limit']}) - {c['description']}")
    if "wall_clock_s" in result:
        lines.append(f"  wall clock {result['wall_clock_s']:.1f} s")
    return lines


def _scatter_snapshot(ax, snap, domain, title):
    x, mat = snap["x"], snap["mat"]
    fl = mat == FLUID
    ax.scatter(x[fl, 0], x[fl, 1], s=0.3, c="#3c78d7", linewidths=0, rasterized=True)
    ax.scatter(x[~fl, 0], x[~fl, 1], s=0.3, c="#cd3232", linewidths=0, rasterized=True)
    if domain is not None:
        lo, hi = domain["lo"], domain["hi"]
        ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal"); ax.set_title(title, fontsize=8); ax.tick_params(labelsize=6)


def plot_case(name: str, result: dict, path) -> None:
    """Write the PNG plot of a case result (works on a result dict or its JSON)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if name == "dam_break":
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
                _scatter_snapshot(fig.add_subplot(gs[1, k]), snap, result.get("_domain"), label)
        fig.suptitle(f"Dam break (a = {a} m, {result['params']['cells_per_a']} cells per a, "
                     f"c = {result['params']['sound_speed_m_s']:.0f} m/s)", fontsize=10)
    elif name == "hydrostatic":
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
        ax2.set_title(f"KE final/peak {ke_ratio:.1e};"
                      f" mass drift {result['mass_max_abs_drift_kg']:.1g} kg", fontsize=9)
        fig.suptitle(f"Hydrostatic tank ({result['dim']}D, {result['params']['cells_per_depth']} cells over the "
                     "depth)",
                     fontsize=10)
    elif name == "flotation":
        runs = result["runs"]
        snap_runs = [r for r in runs if r.get("_snapshots")]
        fig = plt.figure(figsize=(11, 4 + 2.2 * len(snap_runs)))
        gs = fig.add_gridspec(1 + len(snap_runs), 6, height_ratios=[2] + [1] * len(snap_runs))
        ax1 = fig.add_subplot(gs[0, :3])
        markers = {2: "o", 3: "s"}
        for r in runs:
            cs = [c for c in result["cases"] if c["dim"] == r["dim"]]
            exp = np.array([c["expected_draft"] for c in cs]) * 1e3
            dr = np.array([c["draft"] for c in cs]) * 1e3
            dxm = r["params"]["dx_m"] * 1e3
            line = np.linspace(0, exp.max() * 1.15, 10)
            ax1.fill_between(line, line - dxm, line + dxm, alpha=0.15, color=f"C{r['dim']}",
                             label=f"±1 cell ({r['dim']}D, dx = {dxm:.1f} mm)")
            ax1.plot(exp, dr, markers.get(r["dim"], "o"), color=f"C{r['dim']}", label=f"MPM {r['dim']}D")
        lim = max(c["expected_draft"] for c in result["cases"]) * 1.15e3
        ax1.plot([0, lim], [0, lim], "k-", lw=0.8, label="draft = ratio x size")
        ax1.set_xlabel("ratio x size (mm)"); ax1.set_ylabel("measured draft (mm)"); ax1.legend(fontsize=7)
        ax1.grid(alpha=0.3); ax1.set_title("draft (time average over the settled phase)", fontsize=9)
        ax2 = fig.add_subplot(gs[0, 3:])
        for r in runs:
            for c in [c for c in result["cases"] if c["dim"] == r["dim"]]:
                ax2.plot(r["t"], np.asarray(c["series"]["draft"]) / c["size"],
                         "-" if r["dim"] == 2 else "--", lw=1, label=f"{r['dim']}D ratio {c['density_ratio']:g}")
                ax2.axhline(c["density_ratio"], color="gray", lw=0.5)
        ax2.set_xlabel("t (s)"); ax2.set_ylabel("draft / size"); ax2.legend(fontsize=6, ncol=2)
        ax2.grid(alpha=0.3); ax2.set_title("draft over time", fontsize=9)
        for row, r in enumerate(snap_runs):
            for k, (label, snap) in enumerate(list(r["_snapshots"].items())[:3]):
                view = ", front view" if r["dim"] == 3 else ""
                _scatter_snapshot(fig.add_subplot(gs[1 + row, 2 * k:2 * k + 2]), snap, r.get("_domain"),
                                  f"{r['dim']}D {label} (final{view})")
        fig.suptitle("Flotation of flat boxes (width = 2 x size)", fontsize=10)
    elif name == "rigidity":
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
        for r in result["runs"]:
            col = "C0" if r["dim"] == 2 else "C1"
            ax1.semilogy(r["t"][1:], np.maximum(r["max_rel_distance_error"][1:], 1e-12), color=col,
                         label=f"{r['dim']}D ({r['params']['n_body_particles']} particles)")
            ax2.plot(r["t"], r["accumulated_rotation_rad"], color=col, label=f"{r['dim']}D accumulated")
            ax2.plot(r["t"], r["angle_from_initial_rad"], "--", color=col, label=f"{r['dim']}D angle from start")
        ax1.axhline(1e-3, color="k", ls=":", label="limit 1e-3")
        ax1.set_xlabel("t (s)"); ax1.set_ylabel("max relative pairwise distance error"); ax1.legend(fontsize=7)
        ax1.grid(alpha=0.3)
        ax2.set_xlabel("t (s)"); ax2.set_ylabel("rotation (rad)"); ax2.legend(fontsize=7); ax2.grid(alpha=0.3)
        fig.suptitle("Rigidity of a shape-matched cross tumbling in fluid", fontsize=10)
    elif name == "buoyant_rise":
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 6.5))
        par, t = result["params"], np.asarray(result["t"])
        runs = sorted({(c["coupling"], c["resolution"]) for c in result["cases"]})
        styles = ["-", "--", "-.", ":"]
        markers = {"shared": "o", "two_phase": "^"}
        for j, ratio in enumerate(par["density_ratios"]):
            col = f"C{j}"
            cs = sorted((c for c in result["cases"] if c["density_ratio"] == ratio),
                        key=lambda c: (c["coupling"], c["resolution"]))
            for c in cs:
                ax1.plot(t, c["rise_series_m"], styles[runs.index((c["coupling"], c["resolution"])) % 4], color=col,
                         lw=1, label=f"ratio {ratio:g}, {c['coupling']}, res {c['resolution']} "
                                     f"({c['cells_per_radius']:.1f} cells/r)")
            ideal = ideal_rise(t, ratio, par["radius_m"], par["gravity_m_s2"], par["drag_coefficient"])[2]
            floor = par["surface_height_m"] - par["depth_m"] - par["radius_m"]  # about; the wall is 3 cells thick
            ax1.plot(t, np.clip(ideal, -floor, par["depth_m"] - par["radius_m"]), color=col, lw=2.5, alpha=0.3,
                     label=f"ratio {ratio:g}, ideal (C_d = {par['drag_coefficient']:g})")
            for coupling in sorted({c["coupling"] for c in cs}):
                light = [c for c in cs if c["speed_over_terminal"] is not None and c["coupling"] == coupling]
                mk = markers.get(coupling, "s")
                ax2.plot([c["cells_per_radius"] for c in light], [c["speed_over_terminal"] for c in light], mk + "-",
                         color=col, label=f"ratio {ratio:g}, {coupling}: mean speed / v_t")
                ax2.plot([c["cells_per_radius"] for c in light], [c["accel_over_ideal"] for c in light], mk + ":",
                         color=col, mfc="none", label=f"ratio {ratio:g}, {coupling}: initial accel / a0")
        ax1.axhline(par["depth_m"] - par["radius_m"], color="gray", lw=0.6)
        ax1.set_ylim(top=1.15 * (par["depth_m"] - par["radius_m"]))
        ax1.set_xlabel("t (s)"); ax1.set_ylabel("rise relative to the far-field fluid (m)")
        ax1.legend(fontsize=6, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.13)); ax1.grid(alpha=0.3)
        ax1.set_title("ball centre rise (grey line: top of the ball at the initial surface)", fontsize=9)
        ax2.axhline(1.0, color="k", lw=0.8, ls=":")
        ax2.set_xlabel("grid cells per ball radius"); ax2.set_ylabel("simulated / ideal")
        ax2.legend(fontsize=6, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.13)); ax2.grid(alpha=0.3)
        ax2.set_title("fidelity vs resolution", fontsize=9)
        fig.suptitle(f"Buoyant rise of a rigid ball (r = {par['radius_m']} m, 2D, inviscid, "
                     f"g = {par['gravity_m_s2']:g} m/s^2)", fontsize=10)
    else:
        raise ValueError(f"unknown case {name!r}; valid: {sorted(CASES)}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
