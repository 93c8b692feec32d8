"""Material ids and constitutive models (Kirchhoff stress as Taichi functions)."""


from enum import IntEnum

import taichi as ti

from .rotations import polar_rotation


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
