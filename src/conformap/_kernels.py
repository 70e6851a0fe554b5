"""Compiled kernels of the refinement's hot loops (numba, the optional ``fast`` extra).

One pass over the faces with no temporary arrays, the same formulas as the numpy code in
:mod:`conformap.refine` (which stays the reference and the fallback): the angle loss with its
gradient, and the orientation cubic of a step. Measured on the 151k-vertex brain (2 cores): the
loss with its gradient 104 -> 23 ms, the cubic 46 -> 4 ms; the default map 37 -> 27 s. Compiling
takes about 1 s, once: the code is cached beside the module (0.2 s to load). Used for meshes of at
least :data:`MIN_FACES` faces (:func:`available`).

:func:`load` returns the kernels, or None when numba is not installed or ``CONFORMAP_NUMBA=0``.
"""

from __future__ import annotations

import functools
import os
from types import SimpleNamespace

import numpy as np

#: Meshes with fewer faces than this use numpy: importing numba and loading the cached code
#: (about 0.7 s a process; compiling, about 1 s, once per machine) would cost more than the
#: kernels save there (bumpy_sphere(5), 20k faces: the fast preset 0.38 -> 0.67 s with them).
MIN_FACES = 50000


def load() -> SimpleNamespace | None:
    """The compiled kernels, or None (numba missing, or switched off by ``CONFORMAP_NUMBA=0``)."""
    if os.environ.get("CONFORMAP_NUMBA", "1") == "0":
        return None
    return _compile()


def available(m: int) -> SimpleNamespace | None:
    """The kernels for a mesh of ``m`` faces, or None where numpy is the better choice."""
    return load() if m >= MIN_FACES else None


@functools.cache  # compiled once per process (read-only afterwards)
def _compile() -> SimpleNamespace | None:
    try:
        import numba
    except ImportError:
        return None
    jit = numba.njit(cache=True, nogil=True)
    return SimpleNamespace(angle_loss=jit(angle_loss), orientation_cubic=jit(orientation_cubic))


# The kernels, plain Python here (numba compiles them; run uncompiled they are merely slow).


def angle_loss(P, F, theta0, mode, tau, scale, eps, gradient, G, det, c2):
    """:func:`conformap.refine.angle_energy` summed face by face; fills ``G`` (if ``gradient``), ``det``, ``c2``."""
    inv_tau2 = 1.0 / (tau * tau)
    total = 0.0
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        # edge k runs from corner k to k + 1
        e0x, e0y, e0z = P[i1, 0] - P[i0, 0], P[i1, 1] - P[i0, 1], P[i1, 2] - P[i0, 2]
        e1x, e1y, e1z = P[i2, 0] - P[i1, 0], P[i2, 1] - P[i1, 1], P[i2, 2] - P[i1, 2]
        e2x, e2y, e2z = P[i0, 0] - P[i2, 0], P[i0, 1] - P[i2, 1], P[i0, 2] - P[i2, 2]
        # (p1 - p0) x (p2 - p0) = e0 x (-e2)
        cx = -(e0y * e2z - e0z * e2y)
        cy = -(e0z * e2x - e0x * e2z)
        cz = -(e0x * e2y - e0y * e2x)
        det[f] = cx * P[i0, 0] + cy * P[i0, 1] + cz * P[i0, 2]
        area2 = np.sqrt(cx * cx + cy * cy + cz * cz)
        c2[f] = area2
        d0 = -(e0x * e2x + e0y * e2y + e0z * e2z)  # corner 0: edges 0 and reversed 2
        d1 = -(e1x * e0x + e1y * e0y + e1z * e0z)
        d2 = -(e2x * e1x + e2y * e1y + e2z * e1z)
        s0 = s1 = s2 = 0.0
        for k in range(3):
            d = d0 if k == 0 else (d1 if k == 1 else d2)
            e = np.arctan2(area2, d) - theta0[f, k]
            e3 = e * e * e
            if mode == 0:
                value = e * e + e3 * e * inv_tau2
                slope = 2.0 * e + 4.0 * e3 * inv_tau2
            else:
                r = np.sqrt(e * e + eps * eps)
                value = scale * (r - eps) + e3 * e * inv_tau2
                slope = scale * e / r + 4.0 * e3 * inv_tau2
            total += value
            if k == 0:
                s0 = slope
            elif k == 1:
                s1 = slope
            else:
                s2 = slope
        if not gradient:
            continue
        inv = 1.0 / max(area2, 2.2250738585072014e-308)
        nx, ny, nz = cx * inv, cy * inv, cz * inv
        for k in range(3):
            if k == 0:
                ex, ey, ez, w, a, b = e0x, e0y, e0z, s0 - s1, i0, i1
            elif k == 1:
                ex, ey, ez, w, a, b = e1x, e1y, e1z, s1 - s2, i1, i2
            else:
                ex, ey, ez, w, a, b = e2x, e2y, e2z, s2 - s0, i2, i0
            w /= ex * ex + ey * ey + ez * ez
            gx, gy, gz = w * (ny * ez - nz * ey), w * (nz * ex - nx * ez), w * (nx * ey - ny * ex)
            G[a, 0] += gx
            G[a, 1] += gy
            G[a, 2] += gz
            G[b, 0] -= gx
            G[b, 1] -= gy
            G[b, 2] -= gz
    return total


def orientation_cubic(P, D, F, out):
    """:func:`conformap.refine._orientation_cubic` face by face, into ``out`` (4, m)."""
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        ax, ay, az = P[i0, 0], P[i0, 1], P[i0, 2]
        e1x, e1y, e1z = P[i1, 0] - ax, P[i1, 1] - ay, P[i1, 2] - az
        e2x, e2y, e2z = P[i2, 0] - ax, P[i2, 1] - ay, P[i2, 2] - az
        dax, day, daz = D[i0, 0], D[i0, 1], D[i0, 2]
        d1x, d1y, d1z = D[i1, 0] - dax, D[i1, 1] - day, D[i1, 2] - daz
        d2x, d2y, d2z = D[i2, 0] - dax, D[i2, 1] - day, D[i2, 2] - daz
        n0x, n0y, n0z = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        n1x = (d1y * e2z - d1z * e2y) + (e1y * d2z - e1z * d2y)
        n1y = (d1z * e2x - d1x * e2z) + (e1z * d2x - e1x * d2z)
        n1z = (d1x * e2y - d1y * e2x) + (e1x * d2y - e1y * d2x)
        n2x, n2y, n2z = d1y * d2z - d1z * d2y, d1z * d2x - d1x * d2z, d1x * d2y - d1y * d2x
        out[0, f] = ax * n0x + ay * n0y + az * n0z
        out[1, f] = (dax * n0x + day * n0y + daz * n0z) + (ax * n1x + ay * n1y + az * n1z)
        out[2, f] = (dax * n1x + day * n1y + daz * n1z) + (ax * n2x + ay * n2y + az * n2z)
        out[3, f] = dax * n2x + day * n2y + daz * n2z
