"""Material ids and constitutive models (Kirchhoff stress as Taichi functions)."""


from enum import IntEnum

import taichi as ti


class Material(IntEnum):
    """What a particle is. Stored per particle as an ``i32``."""

    FLUID = 0  #: weakly compressible liquid (pressure from J)
    ELASTIC = 1  #: fixed-corotated elastic solid (deformation gradient F)
    RIGID = 2  #: particle of a shape-matched rigid body: no stress, projected every substep
    DRIVER = 3  #: kinematic driver particle: scattered to the grid, never updated by it

    @classmethod
    def parse(cls, name) -> "Material":
        if isinstance(name, cls):
            return name
        try:
            return cls[str(name).upper()]
        except KeyError:
            raise ValueError(f"unknown material {name!r}; valid: {[m.name.lower() for m in cls]}") from None


@ti.func
def rotation_2d(angle):
    c, s = ti.cos(angle), ti.sin(angle)
    return ti.Matrix([[c, -s], [s, c]])


@ti.func
def polar_rotation(a: ti.template()):
    """Rotation part of a square matrix (nearest proper rotation).

    2D uses the closed form; 3D uses the SVD. The caller must pass a matrix of order-one
    entries: Taichi's f32 3D SVD returns the identity for entries near 1e-7.
    """
    r = ti.Matrix.identity(ti.f32, a.n)
    if ti.static(a.n == 2):
        r = rotation_2d(ti.atan2(a[1, 0] - a[0, 1], a[0, 0] + a[1, 1]))
    else:
        u, _sig, v = ti.svd(a)
        r = u @ v.transpose()
    return r


@ti.func
def extract_rotation_3d(a, r0, iterations: ti.template()):
    """Rotation part of ``a``, refined from the guess ``r0`` (Mueller et al. 2016, "A robust
    method to extract the rotational part of deformations"): each iteration rotates ``r``
    about ``sum_i r_i x a_i / |sum_i r_i . a_i|``. Warm-started from the last substep's
    rotation it converges in a few iterations, is robust to degenerate and reflected ``a``,
    and is far smaller to compile than Taichi's 3D SVD."""
    r = r0
    for _ in range(iterations):
        num = ti.Vector.zero(ti.f32, 3)
        den = 0.0
        for i in ti.static(range(3)):
            num += r[:, i].cross(a[:, i])
            den += r[:, i].dot(a[:, i])
        omega = num / (ti.abs(den) + 1e-9)
        w = omega.norm()
        if w > 1e-9:
            k = omega / w
            kx = ti.Matrix([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
            r = (ti.Matrix.identity(ti.f32, 3) + ti.sin(w) * kx + (1.0 - ti.cos(w)) * kx @ kx) @ r
    # re-orthonormalise (rounding only)
    c0 = r[:, 0].normalized()
    c1 = (r[:, 1] - c0.dot(r[:, 1]) * c0).normalized()
    return ti.Matrix.cols([c0, c1, c0.cross(c1)])


@ti.func
def fluid_kirchhoff_stress(j, bulk_modulus, viscosity, c, dim: ti.template()):
    """tau = -p J I + viscous part, with pressure p = K (1 - J) and tau_visc = mu J (C + C^T)."""
    tau = bulk_modulus * j * (j - 1.0) * ti.Matrix.identity(ti.f32, dim)
    if viscosity > 0.0:
        tau += viscosity * j * (c + c.transpose())
    return tau


@ti.func
def fixed_corotated_kirchhoff_stress(f, mu, lam):
    """tau = 2 mu (F - R) F^T + lambda J (J - 1) I (Stomakhin et al. 2012)."""
    r = polar_rotation(f)
    j = f.determinant()
    return 2.0 * mu * (f - r) @ f.transpose() + lam * j * (j - 1.0) * ti.Matrix.identity(ti.f32, f.n)
