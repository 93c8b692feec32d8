"""Physical constants and the reference data and models the validation cases compare with."""

from __future__ import annotations

import math

import numpy as np

GRAVITY = 9.81  #: m/s^2, acts along -y
WATER_DENSITY = 1000.0  #: kg/m^3 (the 2D solver reads it per unit area: kg/m^2 per metre of depth)
WATER_VISCOSITY = 1.0e-3  #: Pa s, water at 20 C
MARTIN_MOYCE_A = 0.05715  #: m, column width a = 2.25 in of Martin & Moyce's n^2 = 2 series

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
