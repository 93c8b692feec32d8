"""Rigidity (2D and 3D, see ``dims``).

A shape-matched body spun up and dropped into a pool tumbles; every pairwise distance of its
particles must keep its initial value.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..sim import geometry
from ..sim.scene import SceneBuilder
from .common import (DEFAULT_CFL, case_runner, check, flow_checks, make_solver, n_records, per_dim, record, tank,
                     time_step)
from .measure import max_speed, rotation_angle
from .references import GRAVITY, WATER_DENSITY, WATER_VISCOSITY
from .report import Case, register

MAX_DISTANCE_ERROR = 1e-3  #: largest relative change of a pairwise particle distance of a rigid body


@case_runner
def run_single_dim(dim: int = 2, cells_per_size: int = 8, duration_s: float = 0.4, size_m: float = 0.05,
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
    initial values (max relative error must stay < :data:`MAX_DISTANCE_ERROR`); the rotation the
    body accumulates (integrated |omega| dt) must exceed ``min_rotation_rad`` and its largest
    angle from the initial orientation is recorded."""
    g, rho = float(gravity_m_s2), float(density_kg_m3)
    dx = size_m / int(cells_per_size)
    width = pool_width_size * size_m
    depth = pool_depth_size * size_m
    domain, fluid = tank(dim, dx, width, (pool_depth_size + 0.5) * size_m, sound_speed_m_s, rho, viscosity_pa_s)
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
    solver = make_solver(layout, [state], g, dt=dt, substeps=substeps)

    iu = np.triu_indices(n_body, k=1)

    def pair_distances(x):
        diff = x.astype(np.float64)[iu[0]] - x.astype(np.float64)[iu[1]]
        return np.sqrt(np.sum(diff * diff, axis=1))

    d0 = pair_distances(solver.particles(0)["x"][start:start + n_body])
    r0 = solver.body_state()["rotation"][0, 0].astype(np.float64)
    err, turned, angle_from_start, omega_norm, vmax = [], [], [], [], []

    def observe(i, t):
        p = solver.particles(0)
        bs = solver.body_state()
        d = pair_distances(p["x"][start:start + n_body])
        w = float(np.linalg.norm(bs["angular_velocity"][0, 0]))
        # trapezoidal |omega| dt since the last record
        turned.append(turned[-1] + 0.5 * (w + omega_norm[-1]) * record_interval_s if i > 0 else 0.0)
        err.append(float(np.max(np.abs(d - d0) / d0)))
        omega_norm.append(w)
        r = bs["rotation"][0, 0].astype(np.float64)
        angle_from_start.append(rotation_angle(r @ r0.T))
        vmax.append(max_speed(p))

    ts = record(solver, n_records(duration_s, record_interval_s), record_interval_s, observe)
    unstable = bool(solver.unstable[0])
    max_err, accumulated = float(max(err)), turned[-1]
    checks = {
        f"rigid_{dim}d": check(max_err, MAX_DISTANCE_ERROR, max_err < MAX_DISTANCE_ERROR,
                               "max relative pairwise distance error"),
        f"rotated_{dim}d": check(accumulated, min_rotation_rad, accumulated > min_rotation_rad,
                                 "accumulated rotation in the fluid (rad): the body really tumbled"),
        **flow_checks(fluid, max(vmax), unstable, f"_{dim}d"),
    }
    return {
        "case": "rigidity", "dim": dim,
        "params": {"shape": "cross", "density_kg_m3": rho, "sound_speed_m_s": fluid.sound_speed,
                   "bulk_modulus_pa": fluid.bulk_modulus, "gravity_m_s2": g, "dx_m": dx, "dt_s": dt,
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


@case_runner
def run(dims: Sequence[int] = (2, 3), cells_per_size_3d: int = 4, duration_3d_s: float = 0.3,
             pool_width_size_3d: float = 4.0, **settings) -> dict:
    """Rigidity in every dimension of ``dims`` (see :func:`run_single_dim`, whose parameters
    but ``dim`` ``settings`` may set); the 3D run uses the ``*_3d`` settings."""
    runs, settings = per_dim(run_single_dim, dims, settings, {
        "cells_per_size": cells_per_size_3d, "duration_s": duration_3d_s, "pool_width_size": pool_width_size_3d})
    return {
        "case": "rigidity",
        "params": settings,
        "runs": runs,
        "max_error": max(r["max_error"] for r in runs),
        "checks": {k: v for r in runs for k, v in r["checks"].items()},
        "units": {"t": "s", "max_rel_distance_error": "1", "rotation": "rad"},
    }


def summary(result: dict) -> list:
    return [f"rigidity {r['dim']}D: max relative pairwise distance error {r['max_error']:.2e} while "
            f"turning {r['total_rotation_rad']:.1f} rad (max {math.degrees(r['max_angle_from_initial_rad']):.0f}"
            f" deg from the start)" for r in result["runs"]]


def plot(result: dict):
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for r in result["runs"]:
        col = "C0" if r["dim"] == 2 else "C1"
        ax1.semilogy(r["t"][1:], np.maximum(r["max_rel_distance_error"][1:], 1e-12), color=col,
                     label=f"{r['dim']}D ({r['params']['n_body_particles']} particles)")
        ax2.plot(r["t"], r["accumulated_rotation_rad"], color=col, label=f"{r['dim']}D accumulated")
        ax2.plot(r["t"], r["angle_from_initial_rad"], "--", color=col, label=f"{r['dim']}D angle from start")
    ax1.axhline(MAX_DISTANCE_ERROR, color="k", ls=":", label=f"limit {MAX_DISTANCE_ERROR:g}")
    ax1.set_xlabel("t (s)"); ax1.set_ylabel("max relative pairwise distance error"); ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("t (s)"); ax2.set_ylabel("rotation (rad)"); ax2.legend(fontsize=7); ax2.grid(alpha=0.3)
    fig.suptitle("Rigidity of a shape-matched cross tumbling in fluid", fontsize=10)
    return fig


CASE = register(Case("rigidity", run, summary, plot))
