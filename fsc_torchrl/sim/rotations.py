"""Rotation matrices as Taichi functions (the NumPy ones for sampling shapes are in geometry.py)."""


import taichi as ti


@ti.func
def rotation_2d(angle):
    c, s = ti.cos(angle), ti.sin(angle)
    return ti.Matrix([[c, -s], [s, c]])


@ti.func
def cross_product_matrix(k):
    """``[k]_x`` with ``[k]_x r = k x r`` (3D)."""
    return ti.Matrix([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])


@ti.func
def axis_angle_rotation(k, theta):
    """Rotation by ``theta`` (rad) about the unit axis ``k`` (Rodrigues' formula, 3D)."""
    kx = cross_product_matrix(k)
    return ti.Matrix.identity(ti.f32, 3) + ti.sin(theta) * kx + (1.0 - ti.cos(theta)) * kx @ kx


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
            r = axis_angle_rotation(omega / w, w) @ r
    # re-orthonormalise (rounding only)
    c0 = r[:, 0].normalized()
    c1 = (r[:, 1] - c0.dot(r[:, 1]) * c0).normalized()
    return ti.Matrix.cols([c0, c1, c0.cross(c1)])
