"""Batched MLS-MPM simulation of coupled solid-fluid systems in Taichi (2D and 3D).

Knows nothing about torch, TorchRL or rewards: tasks build a :class:`SceneLayout` and per-env
:class:`SceneState` with a :class:`SceneBuilder`, then drive an :class:`MPMSolver`.
"""

from . import geometry
from .config import Domain, ElasticMaterial, FluidMaterial, SolverConfig
from .materials import Material
from .runtime import available_cores, init_taichi
from .scene import (BodySpec, Collider, DriverParams, SceneBuilder, SceneLayout, SceneState, SpoutParams,
                    WallParams)
from .solver import MPMSolver
from .solver_pool import acquire_solver, set_solver_reuse

__all__ = [
    "BodySpec", "Collider", "Domain", "DriverParams", "ElasticMaterial", "FluidMaterial", "Material", "MPMSolver",
    "SceneBuilder", "SceneLayout", "SceneState", "SolverConfig", "SpoutParams", "WallParams", "available_cores",
    "acquire_solver", "geometry", "init_taichi", "set_solver_reuse",
]
