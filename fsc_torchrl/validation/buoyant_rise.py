"""Buoyant rise (2D, several grid resolutions, both rigid-fluid couplings).

Light rigid balls rise from rest through still fluid; their rise speed and initial acceleration
against the ideal inviscid cylinder (added mass 1, drag-limited terminal speed, see
:func:`~fsc_torchrl.validation.references.ideal_rise`). Documents a known limit: with the
``shared`` coupling a ball 1-3 cells in radius drags fluid nodes along and rises far slower than
that, ``two_phase`` faster; the checks are invariants (lighter rises faster, every light ball
rises, the finer grid rises faster, two_phase rises faster than shared).
"""

from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np

from ..sim import geometry
from ..sim.config import Domain, FluidMaterial
from .common import BOUNDARY_CELLS, body_in_pool_envs, case_runner, check, make_solver, n_records, record
from .measure import FLUID, env_particles, max_speed
from .references import ideal_rise
from .report import Case, register


@case_runner
def run(resolutions: Sequence[int] = (64, 128), density_ratios: Sequence[float] = (0.16, 0.56, 0.875),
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
    otherwise shift the effective ratio noticeably. Its centre height is recorded every
    ``record_interval_s``; per (resolution, ratio):

    ``rise_m``
        height gained relative to the far-field fluid (``rise_series_m``: centre height minus its
        start minus the mean height shift ``fluid_shift_m`` of the fluid at the ball's starting
        height farther than ``tank_m / 4`` along x) by ``duration_s`` or by the first record where
        the centre is within one radius of the initial surface height (the ball's top reached the
        surface), whichever first. The pool starts uncompressed (J = 1), settles by ~``rho g H / K``
        and rings acoustically (inviscid: undamped), which moves every ball too; the difference
        removes that (``rise_absolute_m`` keeps it);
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
    the ball its own momentum and rises faster. The checks are invariants, not the fidelity
    target, per coupling: lighter balls rise faster at every resolution, every ball lighter than
    the fluid rises, every env stays finite; with ``shared``, the finest grid gives a faster rise
    than the coarsest for the ratio nearest ``resolution_ratio``; and ``two_phase`` rises faster
    than ``shared`` at every resolution for that ratio.
    """
    g, rho, r_b = float(gravity_m_s2), float(fluid_density_kg_m3), float(radius_m)
    ratios = [float(r) for r in density_ratios]
    resolutions = [int(n) for n in resolutions]
    n_steps = n_records(duration_s, record_interval_s)
    t = np.arange(n_steps + 1) * record_interval_s
    n_fit = max(3, int(round(accel_window_s / record_interval_s)) + 1)
    i_window = max(1, int(round(rise_window_s / record_interval_s)))
    fluid = FluidMaterial(density=rho, bulk_modulus=float(bulk_modulus), viscosity=float(viscosity_pa_s))
    centre = np.array([0.5 * tank_m, surface_height_m - depth_m])
    top = surface_height_m - r_b  # the centre height at which the ball's top meets the initial surface
    runs, cases, checks = [], [], {}
    for coupling, res in itertools.product(couplings, resolutions):
        tag = f"{coupling}_res{res}"
        dx = tank_m / res
        domain = Domain((tank_m, tank_m), dx=dx, boundary="slip", boundary_cells=BOUNDARY_CELLS)
        lo = np.array(domain.interior_lo)
        layout, states, spacing = body_in_pool_envs(domain, fluid, geometry.Ball(r_b), centre,
                                                    [r * rho for r in ratios], lo,
                                                    [domain.interior_hi[0], surface_height_m], seed,
                                                    displaced_volume=True)
        substeps = max(1, int(round(record_interval_s * res / (64 * dt_at_res64_s))))
        dt = record_interval_s / substeps
        solver = make_solver(layout, states, g, dt=dt, substeps=substeps, max_grid_speed=max_grid_speed_m_s,
                             rigid_coupling=coupling)
        y, shift, vmax = _record_heights(solver, n_steps, record_interval_s, centre, spacing, tank_m)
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
                "coupling": coupling, "resolution": res, "density_ratio": ratio, "dx_m": dx,
                "cells_per_radius": r_b / dx,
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
        runs.append({"coupling": coupling, "resolution": res, "dx_m": dx, "dt_s": dt,
                     "substeps_per_record": substeps, "grid": list(domain.res), "n_particles": int(layout.capacity),
                     "n_body_particles": int(layout.n_body_particles), "cells_per_radius": r_b / dx,
                     "max_particle_speed": vmax, "sound_speed_m_s": fluid.sound_speed})
        checks.update(_run_checks(run_cases, tag, unstable))
    checks.update(_comparison_checks(cases, ratios, resolutions, couplings, resolution_ratio))
    return {
        "case": "buoyant_rise", "dim": 2,
        "params": {"density_ratios": ratios, "sound_speed_m_s": fluid.sound_speed, "boundary": "slip"},
        "t": t.tolist(), "runs": runs, "cases": cases, "checks": checks,
        "units": {"t": "s", "y_m": "m (ball centre height, domain coordinates)", "rise_m": "m",
                  "mean_rise_speed_m_s": "m/s", "initial_acceleration_m_s2": "m/s^2", "cells_per_radius": "1"},
    }


def _record_heights(solver, n_steps: int, record_interval_s: float, centre: np.ndarray, spacing: float,
                    tank_m: float) -> tuple:
    """``(y, shift, vmax)`` over the records: every env's ball centre height (m), the mean height
    change (m) of its far-field fluid band (the fluid at the ball's starting height farther than
    ``tank_m / 4`` along x) and the largest particle speed (m/s). After every env became unstable
    the last record is repeated (unstable envs are frozen)."""
    y = np.full((n_steps + 1, solver.num_envs), np.nan)
    shift = np.full_like(y, np.nan)
    vmax, bands = [], []

    def observe(i, t):
        y[i] = solver.body_state()["position"][:, 0, 1]
        ps = env_particles(solver)
        if not bands:
            bands.extend((p["mat"] == FLUID) & p["active"] & (np.abs(p["x"][:, 1] - centre[1]) < spacing)
                         & (np.abs(p["x"][:, 0] - centre[0]) > 0.25 * tank_m) for p in ps)
        shift[i] = [p["x"][b, 1].mean() for p, b in zip(ps, bands)]
        vmax.append(max_speed(*ps))

    last = len(record(solver, n_steps, record_interval_s, observe, until_all_unstable=True)) - 1
    y[last + 1:], shift[last + 1:] = y[last], shift[last]
    return y, shift - shift[0], vmax


def _run_checks(run_cases: list, tag: str, unstable: np.ndarray) -> dict:
    """The invariants of one (coupling, resolution) run."""
    by_ratio = sorted(run_cases, key=lambda c: c["density_ratio"])
    gaps = [a["mean_rise_speed_m_s"] - b["mean_rise_speed_m_s"] for a, b in zip(by_ratio, by_ratio[1:])]
    checks = {f"lighter_rises_faster_{tag}": check(
        min(gaps) if gaps else 0.0, 0.0, all(d > 0 for d in gaps),
        "min over neighbouring density ratios of the lighter ball's mean rise speed minus the heavier's (m/s)")}
    light = [c["rise_m"] for c in run_cases if c["density_ratio"] < 1.0]
    if light:
        checks[f"light_balls_rise_{tag}"] = check(min(light), 0.0, min(light) > 0,
                                                  "smallest rise (m) of the balls lighter than the fluid")
    checks[f"stable_{tag}"] = check(bool(unstable.any()), False, not unstable.any(), "every env stayed finite")
    return checks


def _comparison_checks(cases: list, ratios: list, resolutions: list, couplings: Sequence[str],
                       resolution_ratio: float) -> dict:
    """Across runs, for the light ratio nearest ``resolution_ratio``: the finer grid rises faster
    (shared) and two_phase rises faster than shared."""
    checks = {}
    light = [r for r in ratios if r < 1.0]
    ref = min(light, key=lambda r: abs(r - resolution_ratio)) if light else None
    speed = {(c["coupling"], c["resolution"]): c["mean_rise_speed_m_s"] for c in cases if c["density_ratio"] == ref}
    lo_res, hi_res = min(resolutions), max(resolutions)
    if ref is not None and hi_res > lo_res and "shared" in couplings:
        # shared only: its halo error shrinks with the grid; two_phase is not monotonic below
        # ~1.3 cells per radius
        hi, lo = speed["shared", hi_res], speed["shared", lo_res]
        checks["finer_grid_rises_faster_shared"] = check(
            hi / lo if lo else float("inf"), 1.0, hi > lo,
            f"shared: mean rise speed at res {hi_res} / at res {lo_res}, density ratio {ref:g}")
    if ref is not None and {"shared", "two_phase"} <= set(couplings):
        for res in resolutions:
            two, one = speed["two_phase", res], speed["shared", res]
            checks[f"two_phase_rises_faster_res{res}"] = check(
                two / one if one else float("inf"), 1.0, two > one,
                f"mean rise speed two_phase / shared at res {res}, density ratio {ref:g}")
    return checks


def summary(result: dict) -> list:
    lines = []
    for c in result["cases"]:
        sv = "n/a" if c["speed_over_terminal"] is None else f"{c['speed_over_terminal']:.2f}"
        av = "n/a" if c["accel_over_ideal"] is None else f"{c['accel_over_ideal']:.2f}"
        lines.append(f"buoyant_rise {c['coupling']} res {c['resolution']} ratio {c['density_ratio']:g}: "
                     f"{c['cells_per_radius']:.2f} cells/radius, rise {c['rise_m'] * 1e3:+.0f} mm by "
                     f"{c['rise_end_s']:.2f} s; mean rise speed {c['mean_rise_speed_m_s']:+.3f} m/s = {sv} v_t "
                     f"({c['terminal_speed_m_s']:+.2f} m/s); initial accel {c['initial_acceleration_m_s2']:+.1f}"
                     f" m/s^2 = {av} a0 ({c['ideal_initial_acceleration_m_s2']:+.1f} m/s^2)")
    return lines


def plot(result: dict):
    import matplotlib.pyplot as plt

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
    return fig


CASE = register(Case("buoyant_rise", run, summary, plot))
