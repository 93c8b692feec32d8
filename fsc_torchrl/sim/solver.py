"""Batched MLS-MPM solver (2D and 3D) with fluid, elastic and shape-matched rigid solids.

One :class:`MPMSolver` simulates ``num_envs`` independent envs inside the same kernels; every
particle and grid field has a leading env axis and every env has its own grid. The physics of
one particle or grid node is written once, as Taichi functions, and run by one of two schedules:

``env_parallel`` (CPU)
    one parallel loop over envs; each env's thread runs all substeps of a control step
    (drivers, emission, P2G, grid update, G2P, shape matching) with plain read-modify-write
    scatter. One launch per control step, no float atomics, deterministic (the fastest on a
    CPU, where atomics in P2G cost several times more).
``private_grids`` (CPU, fewer envs than threads)
    one launch per substep; each env's particles are dealt in blocks to ``grid_copies``
    threads, each scattering with plain read-modify-write into its own copy of the env's grid;
    one pass over the box of touched nodes sums the copies (zeroing them: the clear costs
    nothing more) and updates the grid; G2P is parallel over the same blocks. Drivers, spouts
    and rigid projection run serially per env. Deterministic (fixed blocks, fixed summation
    order, particles leaving the fluid region are returned to the pool in index order, as in
    ``env_parallel``), and equal to ``env_parallel`` up to float rounding. A single large env
    then uses every core; ``rigid_coupling="shared"`` only (``two_phase`` fluid particles read
    the bodies' complete volume on the grid while they scatter).
``particle_parallel`` (GPU)
    one launch per phase and substep, each parallel over all envs' particles or nodes, with
    atomic scatter.

Every ``SolverConfig.sort_every`` control steps (auto: large envs only) an env's fluid is
reordered by grid cell (:meth:`~.particles.Particles.sort_pool`), whatever the schedule.

MLS-MPM (Hu et al. 2018) with quadratic B-splines and APIC transfer; substep order: drivers,
walls and spouts move; clear grid; P2G; grid update (gravity, walls); G2P; rigid projection.
(``env_parallel`` clears and updates only the box of nodes its particles touch.)

Rigid bodies couple to the fluid in one of two ways (``SolverConfig.rigid_coupling``; coupling.py):

``shared`` (default)
    One velocity field for everything (plain MPM): a body moves with the average velocity of
    the nodes its particles touch, fluid included, and its particles answer volume change with
    the fluid's pressure (see rigid.py). A body only 1-3 cells in radius drags a halo of fluid
    with it and rises far slower than physics says (``recipes/validate_physics.py
    case=buoyant_rise``). The benchmark tasks' heuristics and results are tuned for it.
``two_phase``
    Bodies carry their own momentum on a second grid field; fluid (with elastic solids) and
    bodies share one pressure. Every particle's stress goes into one force per node, which each
    phase gets in proportion to its share of the node's volume (the two-fluid model's
    ``-alpha_k grad p``), and the volume ratio ``J`` of fluid and rigid particles follows the
    divergence of the volume-weighted mixture velocity, so fluid pushed into a body is
    compressed and pushed back. The phases slip past each other (inviscid); drivers scatter
    into both fields, so they push fluid and bodies alike. Small bodies rise faster than with
    ``shared`` (nearer to the ideal) at a higher cost per step; nothing stops fluid from
    overlapping a body except that pressure, so a few fluid particles can sit inside a small
    rising ball. Figures of both: docs/design/measurements.md.
"""


from typing import Optional, Sequence

import numpy as np
import taichi as ti

from .boundary import DomainBoundary
from .colliders import Colliders
from .config import SolverConfig
from .coupling import COUPLINGS, SharedCoupling
from .drivers import Drivers
from .materials import Material, fixed_corotated_kirchhoff_stress, fluid_kirchhoff_stress
from .particles import Particles
from .render import Renderer
from .rigid import RigidBodies
from .runtime import current_runtime, init_taichi
from .sampling import VelocitySampler
from .scene import SceneLayout, SceneState, angular_dim
from .spouts import Spouts
from .stencil import APIC_D_INV_CELLS, interior_quadratic_stencil
from .walls import MovingWalls

ENV_LOOP_MIN_ITERATIONS = 2048
#: envs of at least this many particles are "large": ``schedule="auto"`` runs them with
#: ``private_grids`` on the CPU when there are fewer envs than threads (below it the extra
#: launches and the summing pass cost more than the second thread saves), and
#: ``sort_every=None`` sorts their fluid every :data:`AUTO_SORT_EVERY` control steps (smaller
#: envs stay in cache); docs/benchmark/README.md
LARGE_ENV_PARTICLES = 8000
AUTO_SORT_EVERY = 10
#: ``private_grids`` deals an env's particles to its threads in blocks of this many (a block's
#: particles are neighbours in memory; dealing them round-robin balances the active ones)
PRIVATE_BLOCK = 64
J_MIN = 0.05  # floor on the fluid volume ratio: keeps the pressure finite under extreme compression


def env_loop_stride(num_envs: int) -> int:
    """Taichi's CPU thread pool runs a parallel loop on one thread unless it has more than
    about 600 chunks (docs/design/measurements.md), so env-parallel loops run
    ``num_envs * stride`` iterations and work on every ``stride``-th one."""
    return max(1, -(-ENV_LOOP_MIN_ITERATIONS // num_envs))


def resolve_schedule(schedule: str, *, is_gpu: bool, num_envs: int, threads: Optional[int], capacity: int,
                     coupling: str) -> str:
    """The schedule a solver runs for ``SolverConfig.schedule`` (see the module docstring):
    ``auto`` resolved for the machine and the scene; ``private_grids`` refused where it cannot run."""
    if schedule == "auto":
        if is_gpu:
            return "particle_parallel"
        if (threads or 1) > num_envs and capacity >= LARGE_ENV_PARTICLES and coupling == "shared":
            return "private_grids"
        return "env_parallel"
    if schedule == "private_grids":
        if is_gpu:
            raise ValueError("schedule='private_grids' is a CPU schedule; on a GPU use 'particle_parallel' (or 'auto')")
        if coupling != "shared":
            raise ValueError(f"schedule='private_grids' needs rigid_coupling='shared', got rigid_coupling={coupling!r} "
                             "(two_phase fluid reads the bodies' whole volume on the grid while it scatters); "
                             "use 'env_parallel' or 'auto'")
    return schedule


def _is_bad(x):
    """True if any component is NaN/inf (checked on the bits: immune to fast-math folding)."""
    bad = 0
    for i in ti.static(range(x.n)):
        if (ti.bit_cast(x[i], ti.u32) & ti.u32(0x7F800000)) == ti.u32(0x7F800000):
            bad = 1
    return bad


_is_bad = ti.func(_is_bad)


@ti.data_oriented
class MPMSolver:
    """Batched MLS-MPM simulation of one :class:`SceneLayout`.

    Parameters
    ----------
    layout:
        What every env shares (domain, materials, bodies, drivers, ...).
    config:
        Time step, substeps per control step, gravity, schedule.
    num_envs:
        Number of envs simulated together.
    sample_res:
        Nodes per axis of the observation grid that :meth:`velocity_field` samples the fluid
        velocity on (default: the simulation grid).
    """

    def __init__(self, layout: SceneLayout, config: SolverConfig = SolverConfig(), num_envs: int = 1,
                 sample_res: Optional[Sequence[int]] = None):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        runtime = current_runtime() or init_taichi()
        self.layout, self.config, self.num_envs = layout, config, int(num_envs)
        dom = layout.domain
        self.dim = d = layout.dim
        self.res, self.dx = dom.res, dom.dx
        self.inv_dx = 1.0 / dom.dx
        self.dt, self.substeps = config.dt, config.substeps
        self.gravity = config.gravity_vector(d)
        self._check_time_step()
        self.arch, self.threads = runtime.arch, runtime.threads
        coupling = config.rigid_coupling if layout.n_body_particles > 0 else "shared"  # no bodies: nothing to split
        self.schedule = resolve_schedule(config.schedule, is_gpu=runtime.is_gpu, num_envs=self.num_envs,
                                         threads=self.threads, capacity=layout.capacity, coupling=coupling)
        self.env_stride = env_loop_stride(self.num_envs)

        self.sort_every = config.sort_every
        if self.sort_every is None:
            self.sort_every = AUTO_SORT_EVERY if layout.capacity >= LARGE_ENV_PARTICLES else 0
        self.p = Particles(layout, self.num_envs, sortable=self.sort_every > 0)
        self.colliders = Colliders(layout)
        self.walls = MovingWalls(layout, self.num_envs, self.dt)
        self.drivers = Drivers(layout, self.num_envs, self.dt, self.p)
        self.spouts = Spouts(layout, self.num_envs, self.dt, self.substeps, self.p)
        self.bodies = RigidBodies(layout, self.num_envs, self.p, self.colliders)
        self.sampler = VelocitySampler(layout, self.num_envs, self.p, sample_res, self.env_stride)
        self.renderer = Renderer(layout, self.num_envs, self.p, self.walls)
        # the grid: momentum during P2G, velocity after the grid update (in place, as in every
        # MPM code); in two_phase the fluid phase's, the coupling owns the bodies'
        self.gv = ti.Vector.field(d, ti.f32, shape=(self.num_envs,) + self.res)
        self.gm = ti.field(ti.f32, shape=(self.num_envs,) + self.res)
        # APIC with quadratic B-splines: C = D^-1 sum_i w_i v_i (x_i - x_p), D = dx^2 / 4 I; with
        # offsets in cells that is affine_scale * sum_i w_i v_i (off_i - fx)
        self.affine_scale = APIC_D_INV_CELLS * self.inv_dx  # 1/m
        self.boundary = DomainBoundary(layout, self.walls, config.max_grid_speed)
        self.coupling = COUPLINGS[coupling](self.gv, self.gm, self.p, self.boundary, self.dx, self.affine_scale)
        self.unstable_flag = ti.field(ti.i32, shape=self.num_envs)
        # env_parallel: per env the box [box_lo, box_end) of nodes the last P2G touched; every
        # node outside it holds zeros. The clear and the grid update visit only the box (exact:
        # a node without mass is updated to zeros), so a jet in a large, mostly empty 3D domain
        # does not pay for the whole grid each substep. Starts as the whole grid.
        self.box_lo = ti.Vector.field(d, ti.i32, shape=self.num_envs)
        self.box_end = ti.Vector.field(d, ti.i32, shape=self.num_envs)
        self._whole_grid_boxes()

        fl = layout.fluid
        self.bulk_modulus, self.viscosity, self.tension = fl.bulk_modulus, fl.viscosity, fl.tension
        self.has_elastic = layout.elastic is not None
        self.mu, self.lam = layout.elastic.lame if self.has_elastic else (0.0, 0.0)
        # a particle's stress enters P2G as the affine term -dt D^-1 V tau (1/m^2 * s)
        self.stress_factor = -self.dt * APIC_D_INV_CELLS * self.inv_dx**2
        self.fluid_region = layout.fluid_region
        self.has_fluid_region = layout.fluid_region is not None
        self.n_body_particles = layout.n_body_particles
        self.free_start = layout.free_start
        self.capacity = layout.capacity
        self.park = tuple(s / 2 for s in dom.size)  # where removed particles wait (never read)
        self.v_limit = config.instability_speed
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        self._loaded = np.zeros(self.num_envs, dtype=bool)
        if self.schedule == "private_grids":
            self._allocate_private_grids()

    def _check_time_step(self) -> None:
        cfl = self.layout.fluid.sound_speed * self.dt / self.dx
        if cfl > 1.0:
            raise ValueError(
                f"dt = {self.dt} s is too large: the fluid's speed of sound "
                f"{self.layout.fluid.sound_speed:.3g} m/s crosses {cfl:.2f} cells per substep (must be <= 1)"
            )
        if self.layout.elastic is not None:
            cfl_e = self.layout.elastic.wave_speed * self.dt / self.dx
            if cfl_e > 1.0:
                raise ValueError(f"dt = {self.dt} s is too large for the elastic material "
                                 f"({cfl_e:.2f} cells per substep, must be <= 1)")

    # ---------------------------------------------------------------------------------------
    # physics of one particle / node (shared by both schedules)
    # ---------------------------------------------------------------------------------------
    @ti.func
    def _stress_impulse(self, b, p, mat, c):
        """``-dt 4/dx^2 V tau``: the particle's stress as the APIC affine term it adds to P2G."""
        tau = ti.Matrix.zero(ti.f32, self.dim, self.dim)
        if mat == int(Material.FLUID):
            tau = fluid_kirchhoff_stress(self.p.J[b, p], self.bulk_modulus, self.viscosity, c, self.dim)
        elif mat == int(Material.RIGID):
            # Rigid particles answer volume change with the fluid's pressure (see rigid.py):
            # without it fluid seeps into bodies, which then float too deep.
            j = self.p.J[b, p]
            tau = self.bulk_modulus * j * (j - 1.0) * ti.Matrix.identity(ti.f32, self.dim)
        if ti.static(self.has_elastic):
            if mat == int(Material.ELASTIC):
                tau = fixed_corotated_kirchhoff_stress(self.p.F[b, p], self.mu, self.lam)
        return self.stress_factor * self.p.vol[b, p] * tau

    @ti.func
    def _p2g(self, b, p, atomic: ti.template()):
        return self._p2g_into(self.coupling, b, b, p, atomic)

    @ti.func
    def _p2g_into(self, coupling: ti.template(), row, b, p, atomic: ti.template()):
        """P2G of particle ``p`` of env ``b`` into row ``row`` of ``coupling``'s grid fields
        (the env's own row, or with ``private_grids`` its thread's copy); returns the stencil's base."""
        x, v, m, c = self.p.x[b, p], self.p.v[b, p], self.p.mass[b, p], self.p.C[b, p]
        mat = self.p.mat[b, p]
        base, fx, w = interior_quadratic_stencil(x * self.inv_dx)
        stress = self._stress_impulse(b, p, mat, c)
        coupling.scatter(row, p, mat, v, m, c, base, fx, w, stress, atomic)
        return base

    @ti.func
    def _clear_node(self, b, node):
        self.gv[b, node] = ti.Vector.zero(ti.f32, self.dim)
        self.gm[b, node] = 0.0
        self.coupling.clear_node(b, node)

    @ti.func
    def _grid_node(self, b, node):
        self.coupling.update_node(b, node, self.dt * ti.Vector(self.gravity))

    @ti.func
    def _update_volume_ratio(self, b, p, mat, divergence):
        """Fluid and rigid particles: ``J`` follows the grid velocity's divergence."""
        if mat == int(Material.FLUID) or mat == int(Material.RIGID):
            j = self.p.J[b, p] * (1.0 + self.dt * divergence)
            if ti.static(not self.tension):
                j = ti.min(j, 1.0)
            self.p.J[b, p] = ti.max(j, J_MIN)

    @ti.func
    def _update_deformation_gradient(self, b, p, mat, c):
        if ti.static(self.has_elastic):
            if mat == int(Material.ELASTIC):
                self.p.F[b, p] = (ti.Matrix.identity(ti.f32, self.dim) + self.dt * c) @ self.p.F[b, p]

    @ti.func
    def _inside_fluid_region(self, mat, x):
        """0 for fluid outside the layout's fluid region (to be removed), else 1."""
        inside = 1
        if ti.static(self.has_fluid_region):
            if mat == int(Material.FLUID):
                for a in ti.static(range(self.dim)):
                    if x[a] < self.fluid_region[0][a] or x[a] > self.fluid_region[1][a]:
                        inside = 0
        return inside

    @ti.func
    def _push_out_of_solids(self, b, mat, x: ti.template(), v: ti.template()):
        """Moving walls, then static colliders (bodies are kept out of colliders by rigid.py)."""
        self.walls.project_particle(b, x, v)
        if ti.static(self.colliders.n > 0):
            if mat != int(Material.RIGID):
                self.colliders.push_particle(mat, x, v)

    @ti.func
    def _check_stability(self, b, x, v):
        if _is_bad(v) or _is_bad(x) or v.norm_sqr() > self.v_limit**2:
            self.unstable_flag[b] = 1

    @ti.func
    def _store_or_park(self, b, p, x, v, c, keep):
        if keep:
            self.p.x[b, p] = x
            self.p.v[b, p] = v
            self.p.C[b, p] = c
        else:
            self.p.x[b, p] = ti.Vector(self.park)
            self.p.v[b, p] = ti.Vector.zero(ti.f32, self.dim)

    @ti.func
    def _g2p(self, b, p, atomic: ti.template()):
        """G2P of particle ``p``; a fluid particle that left goes back to the pool."""
        if not self._g2p_keep(b, p):
            self.p.push_free(b, p, atomic)

    @ti.func
    def _g2p_keep(self, b, p):
        """G2P of particle ``p``: 1 if it stays, 0 if it is fluid that left (parked, still
        to be returned to the pool by the caller)."""
        x = self.p.x[b, p]
        mat = self.p.mat[b, p]
        base, fx, w = interior_quadratic_stencil(x * self.inv_dx)
        v, c, divergence = self.coupling.gather(b, mat, base, fx, w)
        x += self.dt * v
        self._update_volume_ratio(b, p, mat, divergence)
        self._update_deformation_gradient(b, p, mat, c)
        keep = self.boundary.hold_particle(mat, x, v)
        keep = keep & self._inside_fluid_region(mat, x)
        self._push_out_of_solids(b, mat, x, v)
        self._check_stability(b, x, v)
        self._store_or_park(b, p, x, v, c, keep)
        return keep

    # ---------------------------------------------------------------------------------------
    # schedule 1: one thread per env, all substeps in one launch (CPU)
    # ---------------------------------------------------------------------------------------
    @ti.func
    def _move_kinematics(self, b, s):
        """Walls and drivers move, drivers' particles are placed, spouts emit (substep ``s``)."""
        self.walls.update(b)
        self.drivers.update(b)
        self.drivers.place_all(b)
        self.spouts.emit(b, s)

    @ti.func
    def _substep_env(self, b, s):
        self._move_kinematics(b, s)
        old_lo, old_end = self.box_lo[b], self.box_end[b]
        self._visit_box(b, old_lo, old_end, True)
        lo = ti.Vector(self.res, ti.i32)
        end = ti.Vector.zero(ti.i32, self.dim)
        for p in range(self.capacity):
            if self.p.active[b, p]:
                base = self._p2g(b, p, False)
                lo = ti.min(lo, base)
                end = ti.max(end, base + 3)  # the 3-node stencil
        if end[0] == 0:  # no active particle: an empty box
            lo = end
        # nodes of the old box outside the new one lost their mass: the update zeroes them
        up_lo, up_end = self._box_union(old_lo, old_end, lo, end)
        self._visit_box(b, up_lo, up_end, False)
        self.box_lo[b], self.box_end[b] = lo, end
        for p in range(self.n_body_particles):
            self._g2p(b, p, False)
        for p in range(self.free_start, self.capacity):
            if self.p.active[b, p]:
                self._g2p(b, p, False)
        self.bodies.project_all(b)

    @ti.func
    def _visit_box(self, b, lo, end, clear: ti.template()):
        """Clear (``clear=True``) or update every node of the box ``[lo, end)``, in nested loops:
        one flat loop over a runtime-sized box would divide per node to find its index."""
        if ti.static(self.dim == 2):
            for i in range(lo[0], end[0]):
                for j in range(lo[1], end[1]):
                    self._visit_node(b, ti.Vector([i, j]), clear)
        else:
            for i in range(lo[0], end[0]):
                for j in range(lo[1], end[1]):
                    for k in range(lo[2], end[2]):
                        self._visit_node(b, ti.Vector([i, j, k]), clear)

    @ti.func
    def _visit_node(self, b, node, clear: ti.template()):
        if ti.static(clear):
            self._clear_node(b, node)
        else:
            self._grid_node(b, node)

    @ti.func
    def _box_union(self, lo_a, end_a, lo_b, end_b):
        """The bounding box of two node boxes ``[lo, end)``; an empty box (``end == lo``) adds nothing."""
        lo, end = lo_a, end_a
        if (end_b - lo_b).min() > 0:
            if (end_a - lo_a).min() > 0:
                lo, end = ti.min(lo_a, lo_b), ti.max(end_a, end_b)
            else:
                lo, end = lo_b, end_b
        return lo, end

    @ti.kernel
    def _advance_env_parallel(self):
        ti.loop_config(block_dim=1)
        for i in range(self.num_envs * self.env_stride):
            if i % self.env_stride == 0:
                b = i // self.env_stride
                if self.unstable_flag[b] == 0:
                    for s in range(self.substeps):
                        self._substep_env(b, s)
                    self.spouts.settle(b)

    # ---------------------------------------------------------------------------------------
    # schedule 2: each env's particles split between threads, one grid copy each (CPU)
    # ---------------------------------------------------------------------------------------
    def _allocate_private_grids(self) -> None:
        """The threads' grid copies (zero between substeps), their boxes of touched nodes and
        the per-block lists of particles leaving the fluid in G2P."""
        b, d = self.num_envs, self.dim
        self.grid_copies = max(2, -(-self.threads // b))  # per env; 2 at least, so that the split is always exercised
        rows = b * self.grid_copies
        self.copy_v = ti.Vector.field(d, ti.f32, shape=(rows,) + self.res)
        self.copy_m = ti.field(ti.f32, shape=(rows,) + self.res)
        self.copy_coupling = SharedCoupling(self.copy_v, self.copy_m, self.p, self.boundary, self.dx, self.affine_scale)
        self.copy_lo = ti.Vector.field(d, ti.i32, shape=rows)
        self.copy_end = ti.Vector.field(d, ti.i32, shape=rows)
        self.n_blocks = -(-self.capacity // PRIVATE_BLOCK)
        self.blocks_per_copy = -(-self.n_blocks // self.grid_copies)
        self.copy_stride = env_loop_stride(rows)
        self.slab_stride = env_loop_stride(b * self.res[0])
        self.leaving = ti.field(ti.i32, shape=(b, self.n_blocks * PRIVATE_BLOCK))  # per block: its leaving particles
        self.leaving_count = ti.field(ti.i32, shape=(b, self.n_blocks))
        self.stepping = ti.field(ti.i32, shape=b)  # 1: stable when this control step began

    @ti.func
    def _env_and_copy(self, i):
        """The env and grid copy of iteration ``i`` of a padded loop over every env's copies."""
        row = i // self.copy_stride
        return row // self.grid_copies, row % self.grid_copies

    @ti.func
    def _copy_block_range(self, copy, k):
        """Particles ``[start, stop)`` of the ``k``-th block dealt to ``copy`` (empty past the end)."""
        block = copy + k * self.grid_copies
        start = ti.min(block * PRIVATE_BLOCK, self.capacity)
        return block, start, ti.min(start + PRIVATE_BLOCK, self.capacity)

    @ti.func
    def _private_p2g(self, b, copy):
        row = b * self.grid_copies + copy
        lo = ti.Vector(self.res, ti.i32)
        end = ti.Vector.zero(ti.i32, self.dim)
        for k in range(self.blocks_per_copy):
            _, start, stop = self._copy_block_range(copy, k)
            for p in range(start, stop):
                if self.p.active[b, p]:
                    base = self._p2g_into(self.copy_coupling, row, b, p, False)
                    lo = ti.min(lo, base)
                    end = ti.max(end, base + 3)
        self.copy_lo[row], self.copy_end[row] = lo, end  # lo > end: none touched (an empty box)

    @ti.func
    def _private_g2p(self, b, copy):
        for k in range(self.blocks_per_copy):
            block, start, stop = self._copy_block_range(copy, k)
            n = 0
            for p in range(start, stop):
                if p < self.n_body_particles or (p >= self.free_start and self.p.active[b, p]):
                    if not self._g2p_keep(b, p):
                        self.leaving[b, start + n] = p
                        n += 1
            if block < self.n_blocks:
                self.leaving_count[b, block] = n

    @ti.func
    def _reduce_node(self, b, node):
        """Sum the env's grid copies at ``node`` into its grid (zeroing them) and update it."""
        mv = ti.Vector.zero(ti.f32, self.dim)
        m = 0.0
        for copy in ti.static(range(self.grid_copies)):
            row = b * self.grid_copies + copy
            mv += self.copy_v[row, node]
            m += self.copy_m[row, node]
            self.copy_v[row, node] = ti.Vector.zero(ti.f32, self.dim)
            self.copy_m[row, node] = 0.0
        self.gv[b, node] = mv
        self.gm[b, node] = m
        self._grid_node(b, node)

    @ti.func
    def _reduce_slab(self, b, i):
        """:meth:`_reduce_node` on the nodes with first index ``i`` inside the box the env's
        copies touched (G2P reads no node outside it; the copies are zero there)."""
        lo = ti.Vector(self.res, ti.i32)
        end = lo
        for copy in range(self.grid_copies):
            row = b * self.grid_copies + copy
            lo, end = self._box_union(lo, end, self.copy_lo[row], self.copy_end[row])
        if i >= lo[0] and i < end[0]:
            if ti.static(self.dim == 2):
                for j in range(lo[1], end[1]):
                    self._reduce_node(b, ti.Vector([i, j]))
            else:
                for j in range(lo[1], end[1]):
                    for k in range(lo[2], end[2]):
                        self._reduce_node(b, ti.Vector([i, j, k]))

    @ti.kernel
    def _substep_private(self, s: ti.i32):
        ti.loop_config(serialize=True)
        for b in range(self.num_envs):
            if s == 0:
                self.stepping[b] = 1 - self.unstable_flag[b]
            if self.stepping[b]:
                self._move_kinematics(b, s)
        ti.loop_config(block_dim=1)
        for i in range(self.num_envs * self.grid_copies * self.copy_stride):
            if i % self.copy_stride == 0:
                b, copy = self._env_and_copy(i)
                if self.stepping[b]:
                    self._private_p2g(b, copy)
        ti.loop_config(block_dim=1)
        for i in range(self.num_envs * self.res[0] * self.slab_stride):
            if i % self.slab_stride == 0:
                b, slab = (i // self.slab_stride) // self.res[0], (i // self.slab_stride) % self.res[0]
                if self.stepping[b]:
                    self._reduce_slab(b, slab)
        ti.loop_config(block_dim=1)
        for i in range(self.num_envs * self.grid_copies * self.copy_stride):
            if i % self.copy_stride == 0:
                b, copy = self._env_and_copy(i)
                if self.stepping[b]:
                    self._private_g2p(b, copy)
        ti.loop_config(serialize=True)
        for b in range(self.num_envs):
            if self.stepping[b]:
                for block in range(self.n_blocks):  # to the pool in index order, as env_parallel does
                    for n in range(self.leaving_count[b, block]):
                        self.p.push_free(b, self.leaving[b, block * PRIVATE_BLOCK + n], False)
                self.bodies.project_all(b)

    @ti.kernel
    def _settle_private(self):
        ti.loop_config(serialize=True)
        for b in range(self.num_envs):
            if self.stepping[b]:
                self.spouts.settle(b)

    def _advance_private_grids(self):
        for s in range(self.substeps):
            self._substep_private(s)
        if self.spouts.n:
            self._settle_private()

    # ---------------------------------------------------------------------------------------
    # schedule 3: one launch per phase, parallel over all envs' particles (GPU)
    # ---------------------------------------------------------------------------------------
    @ti.kernel
    def _pp_kinematics(self, s: ti.i32):
        for b in range(self.num_envs):
            if self.unstable_flag[b] == 0:
                self.walls.update(b)
                self.drivers.update(b)
                self.spouts.emit(b, s)

    @ti.kernel
    def _pp_place_drivers(self):
        for b, i in ti.ndrange(self.num_envs, self.free_start - self.n_body_particles):
            p = i + self.n_body_particles
            for k in ti.static(range(self.drivers.n)):
                start = ti.static(self.drivers.offsets[k])
                if p >= start and p < start + self.drivers.specs[k].n_particles:
                    self.drivers.place_particle(b, k, p)

    @ti.kernel
    def _pp_clear(self):
        for I in ti.grouped(self.gm):
            self._clear_node(I[0], ti.Vector([I[a + 1] for a in ti.static(range(self.dim))]))

    @ti.kernel
    def _pp_p2g(self, start: ti.i32, stop: ti.i32):
        for b, i in ti.ndrange(self.num_envs, stop - start):
            p = start + i
            if self.unstable_flag[b] == 0 and self.p.active[b, p]:
                self._p2g(b, p, True)

    @ti.kernel
    def _pp_grid(self):
        for I in ti.grouped(self.gm):
            b = I[0]
            node = ti.Vector([I[a + 1] for a in ti.static(range(self.dim))])
            if self.unstable_flag[b] == 0:
                self._grid_node(b, node)

    @ti.kernel
    def _pp_g2p(self):
        for b, p in ti.ndrange(self.num_envs, self.capacity):
            if self.unstable_flag[b] == 0 and self.p.active[b, p] and self.p.mat[b, p] != int(Material.DRIVER):
                self._g2p(b, p, True)

    @ti.kernel
    def _pp_bodies(self):
        for b in range(self.num_envs):
            if self.unstable_flag[b] == 0:
                self.bodies.project_all(b)

    @ti.kernel
    def _pp_settle(self):
        for b in range(self.num_envs):
            self.spouts.settle(b)

    def _advance_particle_parallel(self):
        for s in range(self.substeps):
            self._pp_kinematics(s)
            if self.drivers.n:
                self._pp_place_drivers()
            self._pp_clear()
            if self.coupling.bodies_scatter_first:  # the others read the bodies' volume on the grid
                self._pp_p2g(0, self.n_body_particles)
                self._pp_p2g(self.n_body_particles, self.capacity)
            else:
                self._pp_p2g(0, self.capacity)
            self._pp_grid()
            self._pp_g2p()
            if self.bodies.n:
                self._pp_bodies()
        if self.spouts.n:
            self._pp_settle()

    # ---------------------------------------------------------------------------------------
    # public API
    # ---------------------------------------------------------------------------------------
    def reset(self, states, env_ids=None) -> None:
        """Load initial states into some envs; the other envs are not touched.

        Parameters
        ----------
        states:
            One :class:`SceneState` per env in ``env_ids`` (or a single state for all of them).
        env_ids:
            Indices of the envs to reset; default: all.
        """
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
        if ids.size == 0:
            return
        if np.any(ids < 0) or np.any(ids >= self.num_envs) or len(np.unique(ids)) != len(ids):
            raise ValueError(f"env_ids must be distinct indices in [0, {self.num_envs}), got {ids.tolist()}")
        if isinstance(states, SceneState):
            states = [states] * len(ids)
        states = list(states)
        if len(states) != len(ids):
            raise ValueError(f"got {len(states)} states for {len(ids)} envs")
        for s in states:
            if s.layout != self.layout:
                raise ValueError("a SceneState was built for a different layout than this solver's "
                                 "(bodies, drivers, walls, spouts, colliders, materials and capacity must match)")
            for name in ("x", "v", "mass", "volume"):
                if not np.all(np.isfinite(getattr(s, name))):
                    raise ValueError(f"SceneState.{name} has non-finite values")
        ids32 = ids.astype(np.int32)
        self.p.load(ids32, states)
        self.drivers.load(ids32, states)
        self.walls.load(ids32, states)
        self.spouts.load(ids32, states)
        self.bodies.load(ids32)
        self._clear_flags(ids32)
        self.steps[ids] = 0
        self._loaded[ids] = True

    def _whole_grid_boxes(self) -> None:
        self.box_end.from_numpy(np.tile(np.asarray(self.res, dtype=np.int32), (self.num_envs, 1)))

    def reinitialise(self) -> None:
        """Bring this solver back to the state of a new one (every env waits for its reset), so
        that it can serve a new user without recompiling (``solver_pool.py``)."""
        scratch = [self.gv, self.gm, self.box_lo, self.unstable_flag, *self.coupling.scratch_fields,
                   *self.p.scratch_fields]
        if self.schedule == "private_grids":
            scratch += [self.copy_v, self.copy_m, self.copy_lo, self.copy_end, self.leaving, self.leaving_count,
                        self.stepping]
        for field in scratch:  # every state that reset() does not load
            field.fill(0)
        self._whole_grid_boxes()
        self.steps[:] = 0
        self._loaded[:] = False

    @ti.kernel
    def _clear_flags(self, ids: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        for e in range(ids.shape[0]):
            self.unstable_flag[ids[e]] = 0

    def step(self) -> None:
        """Advance every (stable) env by one control step: ``config.substeps`` substeps."""
        if not self._loaded.all():
            raise RuntimeError(f"envs {np.flatnonzero(~self._loaded).tolist()} were never reset")
        if self.schedule == "env_parallel":
            self._advance_env_parallel()
        elif self.schedule == "private_grids":
            self._advance_private_grids()
        else:
            self._advance_particle_parallel()
        self.steps += 1
        if self.sort_every:
            due = np.flatnonzero(self.steps % self.sort_every == 0)  # each env on its own clock
            if due.size:
                self.p.sort_pool(due)

    def _array(self, name, value, shape, dtype=np.float32):
        """Commands: a NumPy array (checked: shape, finite) or a contiguous framework tensor of
        the right shape (passed to the kernel zero-copy; the caller checks its values)."""
        if isinstance(value, np.ndarray) or np.isscalar(value) or isinstance(value, (list, tuple)):
            arr = np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=dtype), shape)
                                       if np.ndim(value) < len(shape) else np.asarray(value, dtype=dtype))
            if arr.shape != tuple(shape):
                raise ValueError(f"{name} must have shape {tuple(shape)}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} has non-finite values: {arr.tolist()}")
            return arr
        if tuple(value.shape) != tuple(shape):
            raise ValueError(f"{name} must have shape {tuple(shape)}, got {tuple(value.shape)}")
        return value

    def set_driver_commands(self, linear_accel, angular_accel) -> None:
        """Commanded accelerations of every driver, held until changed: ``linear_accel``
        ``[num_envs, n_drivers, dim]`` (m/s^2), ``angular_accel`` ``[num_envs, n_drivers, 1|3]`` (rad/s^2)."""
        nd = self.drivers.n
        self.drivers.set_commands(self._array("linear_accel", linear_accel, (self.num_envs, nd, self.dim)),
                                  self._array("angular_accel", angular_accel,
                                              (self.num_envs, nd, angular_dim(self.dim))))

    def set_wall_commands(self, accel) -> None:
        """Commanded acceleration (m/s^2) of every moving wall, ``[num_envs, n_walls]``."""
        self.walls.set_accel(self._array("wall accel", accel, (self.num_envs, self.walls.n)))

    def set_spout_commands(self, center, direction, speed, radius) -> None:
        """Spout pose to reach by the end of the next control step: ``center``, ``direction``
        ``[num_envs, n_spouts, dim]`` (m; direction need not be unit), ``speed`` (m/s) and
        ``radius`` (m) ``[num_envs, n_spouts]``. Radius 0 or speed 0 emits nothing."""
        ns, d = self.spouts.n, self.dim
        speed = self._array("spout speed", speed, (self.num_envs, ns))
        radius = self._array("spout radius", radius, (self.num_envs, ns))
        direction = self._array("spout direction", direction, (self.num_envs, ns, d))
        if isinstance(speed, np.ndarray):
            if np.any(speed < 0) or np.any(radius < 0):
                raise ValueError("spout speed and radius must be >= 0")
            if np.any(np.linalg.norm(direction, axis=-1) == 0):
                raise ValueError("spout direction must be non-zero")
        self.spouts.set_commands(self._array("spout center", center, (self.num_envs, ns, d)), direction,
                                 speed, radius)

    @property
    def unstable(self) -> np.ndarray:
        """``[num_envs]`` bool: envs whose state became non-finite or exploded. They are frozen
        (not stepped) until reset."""
        return self.unstable_flag.to_numpy().astype(bool)

    def body_state(self) -> dict:
        return self.bodies.state()

    def driver_state(self) -> dict:
        return self.drivers.state()

    def wall_state(self) -> dict:
        return self.walls.state()

    def spout_state(self) -> dict:
        return self.spouts.state()

    def velocity_field(self, out=None):
        """Fluid and solid velocity (m/s; drivers excluded) sampled on the observation grid,
        ``[num_envs, dim, *sample_res]``, channels first, axes in x, y(, z) order.

        ``out`` may be a preallocated contiguous float32 array or tensor of that shape (a torch
        tensor on the simulation's device is written in place); otherwise a NumPy array is
        returned."""
        return self.sampler.sample(self.schedule != "particle_parallel", out)  # one thread per env: no atomics

    def render(self, width: int = 256) -> np.ndarray:
        """RGB frames ``[num_envs, H, W, 3]`` uint8 (2D: the scene; 3D: a front view)."""
        return self.renderer.render(width)

    def particles(self, env: Optional[int] = 0) -> dict:
        """NumPy copy of one env's particle arrays (``x``, ``v``, ``J``, ``mass``, ``vol``,
        ``mat``, ``active``); ``env=None``: every env's, with a leading env axis (one copy)."""
        return self.p.to_numpy(env)

    def describe(self) -> dict:
        return {
            "dim": self.dim, "grid": list(self.res), "dx": self.dx, "dt": self.dt, "substeps": self.substeps,
            "num_envs": self.num_envs, "capacity": self.capacity, "bodies": len(self.layout.bodies),
            "drivers": len(self.layout.drivers), "schedule": self.schedule,
            "rigid_coupling": self.coupling.name, "arch": self.arch, "threads": self.threads,
            "sort_every": self.sort_every,
        }
