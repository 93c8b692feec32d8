"""What every validation case shares: tanks and pools, the solver and its one record loop, checks,
and the wrapper that turns a case function into a timed result with its ``params``."""

from __future__ import annotations

import functools
import inspect
import math
import time
from typing import Callable, Optional, Sequence

import numpy as np

from ..sim import geometry
from ..sim.config import Domain, FluidMaterial, SolverConfig
from ..sim.scene import SceneBuilder
from ..sim.solver import MPMSolver
from ..sim.solver_pool import acquire_solver

BOUNDARY_CELLS = 3  #: wall thickness of every validation tank (cells)
SOUND_SPEED_FACTOR = 10.0  #: the speed of sound must exceed the flow speed by this factor
DEFAULT_CFL = 0.4  #: (sound speed + flow speed) * dt / dx


# ----------------------------------------------------------------------------------------------
# scenes and solver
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


def tank(dim: int, dx: float, width_m: float, height_m: float, sound_speed_m_s: float, density_kg_m3: float,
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


def body_in_pool_envs(domain: Domain, fluid: FluidMaterial, shape, centre, densities: Sequence[float],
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


def make_solver(layout, states: list, gravity_m_s2: float, **config) -> MPMSolver:
    """A solver with one env per state of ``states``, reset to them, gravity ``gravity_m_s2``
    along -y and the other :class:`SolverConfig` fields from ``config`` (dt, substeps, ...)."""
    gravity = (0.0, -float(gravity_m_s2)) + (0.0,) * (layout.dim - 2)
    solver = acquire_solver(layout, SolverConfig(gravity=gravity, **config), num_envs=len(states))
    solver.reset(states)
    return solver


def record(solver: MPMSolver, n_steps: int, record_interval_s: float, observe: Callable[[int, float], None],
           until_all_unstable: bool = False) -> list:
    """The record loop of every case: ``observe(i, t)`` at the start (``i = 0``) and after each of
    ``n_steps`` control steps (``t = i * record_interval_s``, s). Stops after the record at which
    an env became unstable (with ``until_all_unstable``: every env; unstable envs are frozen).
    Returns the times (s) of the records made."""
    ts = []
    for i in range(n_steps + 1):
        if i > 0:
            solver.step()
        t = i * record_interval_s
        observe(i, t)
        ts.append(round(t, 9))
        unstable = solver.unstable
        if unstable.all() if until_all_unstable else unstable.any():
            break
    return ts


def n_records(duration_s: float, record_interval_s: float) -> int:
    """Control steps (records after the first) in ``duration_s``."""
    return int(round(duration_s / record_interval_s))


# ----------------------------------------------------------------------------------------------
# checks and results
# ----------------------------------------------------------------------------------------------
def check(value, limit, passed, description) -> dict:
    """One entry of a result's ``checks``."""
    return {"value": value, "limit": limit, "passed": bool(passed), "description": description}


def flow_checks(fluid: FluidMaterial, max_speed: float, unstable: bool, suffix: str = "") -> dict:
    """The checks every case makes: weakly compressible enough, and finite."""
    return {
        f"sound_speed_10x_flow{suffix}": check(fluid.sound_speed / max_speed, SOUND_SPEED_FACTOR,
                                               fluid.sound_speed >= SOUND_SPEED_FACTOR * max_speed,
                                               "speed of sound / max particle speed >= 10"),
        f"stable{suffix}": check(unstable, False, not unstable, "simulation stayed finite"),
    }


def _plain(value):
    """Sequences as lists (as the JSON has them), recursively."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def call_arguments(func: Callable, args: tuple = (), kwargs: Optional[dict] = None) -> dict:
    """Every parameter of ``func`` with the value of this call (defaults filled in; ``**`` ones
    flattened), sequences as lists."""
    bound = inspect.signature(func).bind(*args, **(kwargs or {}))
    bound.apply_defaults()
    out = {}
    for name, value in bound.arguments.items():
        if bound.signature.parameters[name].kind is inspect.Parameter.VAR_KEYWORD:
            out.update({k: _plain(v) for k, v in value.items()})
        else:
            out[name] = _plain(value)
    return out


def case_runner(func: Callable[..., dict]) -> Callable[..., dict]:
    """Turns a case function into a runner: its result's ``params`` become the call's arguments
    (defaults included) updated with what the function put there (derived values: dx, dt, grid,
    ...), and it gets ``wall_clock_s`` and ``all_checks_passed``."""

    @functools.wraps(func)
    def run(*args, **kwargs) -> dict:
        t_start = time.time()
        arguments = call_arguments(func, args, kwargs)
        result = func(*args, **kwargs)
        result["params"] = {**arguments, **result.get("params", {})}
        result["wall_clock_s"] = round(time.time() - t_start, 2)
        result["all_checks_passed"] = bool(all(c["passed"] for c in result["checks"].values()))
        return result

    return run


def per_dim(single: Callable[..., dict], dims: Sequence[int], settings: dict, settings_3d: dict) -> tuple:
    """``(runs, settings)``: ``single`` run once per dimension of ``dims`` with ``settings``
    (``settings_3d`` replacing some of them in 3D), and ``settings`` completed with ``single``'s
    defaults (the parameters every run shares)."""
    settings = {k: v for k, v in call_arguments(single, kwargs=settings).items() if k != "dim"}
    runs = [single(dim=int(d), **{**settings, **(settings_3d if int(d) == 3 else {})}) for d in dims]
    return runs, settings
