"""Flotation (2D and 3D in one case, see ``dims``).

Wide flat boxes (width = 2 x height, hydrostatically stable upright for every density ratio) of
density ratio 0.3-0.8 settle on a pool; their draft must be ``ratio x size`` within one grid cell
and they must stay upright.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..sim import geometry
from .common import (DEFAULT_CFL, body_in_pool_envs, case_runner, check, flow_checks, make_solver, n_records,
                     per_dim, record, tank, time_step)
from .measure import FLUID, env_particles, free_surface_height, max_speed, snapshot, tilt
from .references import GRAVITY, WATER_DENSITY
from .report import Case, register, scatter_snapshot

MAX_SETTLED_TILT = 0.1  #: rad, largest tilt of a box after settling


@case_runner
def run_single_dim(dim: int = 2, density_ratios: Sequence[float] = (0.3, 0.5, 0.8), cells_per_size: int = 8,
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
    g, rho = float(gravity_m_s2), float(density_kg_m3)
    ratios = [float(r) for r in density_ratios]
    dx = size_m / int(cells_per_size)
    width = pool_width_size * size_m
    depth = pool_depth_size * size_m
    domain, fluid = tank(dim, dx, width, (pool_depth_size + 2.0) * size_m, sound_speed_m_s, rho, viscosity_pa_s)
    lo = np.array(domain.interior_lo)
    half = np.array([size_m, 0.5 * size_m] + ([size_m] if dim == 3 else []))  # half extents (m)
    pool = np.array([width, depth] + ([width] if dim == 3 else []))
    centre = lo + 0.5 * pool
    centre[1] = lo[1] + depth - initial_draft_size * size_m + half[1]

    layout, states, spacing = body_in_pool_envs(domain, fluid, geometry.Box(tuple(half)), centre,
                                                [r * rho for r in ratios], lo, lo + pool, seed)
    flow_speed = math.sqrt(2 * g * size_m)
    dt, substeps = time_step(record_interval_s, dx, fluid.sound_speed, flow_speed, cfl)
    solver = make_solver(layout, states, g, dt=dt, substeps=substeps, rigid_coupling=rigid_coupling)
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * dim, indexing="ij")).reshape(dim, -1).T * half
    horiz = [0] if dim == 2 else [0, 2]
    keep_out = keep_out_size * size_m  # free surface measured farther than this from the body's centre
    n_steps = n_records(duration_s, record_interval_s)
    settle_from = int(round((1.0 - settle_fraction) * n_steps))
    keys = ("draft", "tilt", "surface", "bottom", "fluid_in_body", "bottom_pressure")
    series = {k: {key: [] for key in keys} for k in range(len(ratios))}
    vmax, snaps = [], {}

    def observe(i, t):
        bs = solver.body_state()
        ps = env_particles(solver)
        vmax.append(max_speed(*ps))
        for k, p in enumerate(ps):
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
            s["draft"].append(surface - bottom); s["tilt"].append(tilt(rot)); s["surface"].append(surface - lo[1])
            s["bottom"].append(bottom - lo[1]); s["fluid_in_body"].append(inside); s["bottom_pressure"].append(pb)
            if i == n_steps:
                snaps[f"ratio={ratios[k]:g}"] = snapshot(p, every=1 if dim == 2 else 4)

    ts = record(solver, n_steps, record_interval_s, observe)
    unstable = bool(solver.unstable.any())
    cases = []
    for k, r in enumerate(ratios):
        s = series[k]
        d = np.asarray(s["draft"][settle_from:])
        tilts = np.asarray(s["tilt"])
        expected = r * size_m
        pb = float(np.nanmean(s["bottom_pressure"][settle_from:]))
        cases.append({
            "dim": dim, "density_ratio": r, "size": size_m, "draft": float(d.mean()), "draft_std": float(d.std()),
            "expected_draft": expected, "draft_error": float(d.mean() - expected),
            "draft_error_cells": float((d.mean() - expected) / dx), "draft_over_expected": float(d.mean() / expected),
            "dx": dx, "tilt_final_rad": float(tilts[-1]), "tilt_max_settled_rad": float(tilts[settle_from:].max()),
            "tilt_max_rad": float(tilts.max()),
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
        f"draft_within_one_cell_{dim}d": check(worst / dx, 1.0, worst < dx, "max |draft - ratio*size| in cells (< 1)"),
        f"upright_{dim}d": check(worst_tilt, MAX_SETTLED_TILT, worst_tilt < MAX_SETTLED_TILT,
                                 "max tilt after settling (rad)"),
        **flow_checks(fluid, max(vmax), unstable, f"_{dim}d"),
    }
    return {
        "case": "flotation", "dim": dim,
        "params": {"density_ratios": ratios, "density_kg_m3": rho, "sound_speed_m_s": fluid.sound_speed,
                   "bulk_modulus_pa": fluid.bulk_modulus, "gravity_m_s2": g, "dx_m": dx, "dt_s": dt,
                   "substeps_per_record": substeps, "n_particles": int(layout.capacity),
                   "n_body_particles": int(layout.n_body_particles), "grid": list(domain.res)},
        "t": ts, "cases": cases, "max_particle_speed": vmax, "checks": checks,
        "_snapshots": snaps,
        "_domain": {"lo": list(domain.interior_lo), "hi": list(domain.interior_hi)},
    }


@case_runner
def run(dims: Sequence[int] = (2, 3), cells_per_size_3d: int = 4, duration_3d_s: float = 2.0,
              sound_speed_3d_m_s: float = 20.0, pool_width_size_3d: float = 6.0, **settings) -> dict:
    """Flotation in every dimension of ``dims`` (see :func:`run_single_dim`, whose
    parameters but ``dim`` ``settings`` may set, e.g. ``rigid_coupling``); the 3D run uses the
    ``*_3d`` settings (a smaller pool and grid: 3D costs ~ cells^4). The result lists one entry per
    (dim, ratio) in ``cases`` with ``density_ratio``, ``size`` (m) and ``draft`` (m), and the same
    values as parallel lists at the top level."""
    runs, settings = per_dim(run_single_dim, dims, settings, {
        "cells_per_size": cells_per_size_3d, "duration_s": duration_3d_s, "sound_speed_m_s": sound_speed_3d_m_s,
        "pool_width_size": pool_width_size_3d})
    cases = [c for r in runs for c in r["cases"]]
    return {
        "case": "flotation",
        "params": settings,
        "runs": [{k: v for k, v in r.items() if k not in ("cases", "checks")} for r in runs],
        "cases": cases,
        "dim": [c["dim"] for c in cases], "density_ratio": [c["density_ratio"] for c in cases],
        "size": [c["size"] for c in cases], "draft": [c["draft"] for c in cases],
        "checks": {k: v for r in runs for k, v in r["checks"].items()},
        "units": {"size": "m (body height; width = 2 x size)", "draft": "m", "t": "s", "tilt": "rad"},
    }


def summary(result: dict) -> list:
    return [f"flotation {c['dim']}D ratio {c['density_ratio']:.2f}: draft {c['draft'] * 1e3:.2f} mm vs "
            f"ratio*size {c['expected_draft'] * 1e3:.2f} mm ({c['draft_error_cells']:+.2f} cells), "
            f"max settled tilt {math.degrees(c['tilt_max_settled_rad']):.2f} deg" for c in result["cases"]]


def plot(result: dict):
    import matplotlib.pyplot as plt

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
            scatter_snapshot(fig.add_subplot(gs[1 + row, 2 * k:2 * k + 2]), snap, r.get("_domain"),
                             f"{r['dim']}D {label} (final{view})")
    fig.suptitle("Flotation of flat boxes (width = 2 x size)", fontsize=10)
    return fig


CASE = register(Case("flotation", run, summary, plot))
