"""Compiled kernels of the refinement's hot loops (numba, the optional ``fast`` extra).

One pass over the faces with no temporary arrays, the same formulas as the numpy code in
:mod:`conformap.refine` (which stays the reference and the fallback): the angle loss with its
gradient (in threads over slices of the faces: :func:`angle_loss_threaded`), the orientation cubic
of a step, and the step's vertex-wise arithmetic (two arctan2 a face instead of three). Also the
checks' and the factorisations' combinatorics, O(size) where numpy sorts: counting sorts, runs of
equal keys, union-find components and the nested-dissection order. Their gains are measured by
``benchmarks/`` (see the documentation's benchmarks page). Built once per machine ahead of time into an extension module
(:mod:`conformap._compiled.aot`, about 15 s; a millisecond to load), used for meshes of every size; where
that cannot be built, numba's JIT-compiled kernels serve meshes of at least :data:`MIN_FACES` faces.

:func:`load` returns whichever kind there is and :func:`built` the built ones, or None where numba is
not installed; :func:`conformap.backend.resolve_backend` decides whether and for which sizes they are used.
"""

from __future__ import annotations

import functools
import os
import threading
from types import SimpleNamespace

import numpy as np

from conformap._compiled import aot as _aot
from conformap._compiled import mesh_kernels
from conformap._optional import installed

#: Meshes with fewer faces than this use numpy unless the kernels are built ahead of time
#: (:mod:`conformap._compiled.aot`, a millisecond to load): numba's JIT-compiled ones cost 0.75-0.85 s a
#: process to import and set up, more than they save on smaller meshes. The built ones serve
#: every size.
MIN_FACES = 50000
#: Meshes with at least this many faces have their angle loss summed in threads (at most
#: MAX_THREADS), one slice of the faces each.
THREAD_FACES = MIN_FACES
MAX_THREADS = 4
#: ... and the vertex-wise kernels for meshes of at least this many vertices (a closed genus-0
#: mesh has about twice as many faces as vertices).
MIN_POINTS = MIN_FACES // 2


def load() -> SimpleNamespace | None:
    """The compiled kernels, or None (numba missing): the ones built ahead of time where they can
    be built, else numba's JIT-compiled ones."""
    return _compile()


def built() -> SimpleNamespace | None:
    """The kernels built ahead of time (building them once per machine where they are missing), or
    None (numba missing, no C compiler, ``CONFORMAP_AOT=0``)."""
    return _built()


def threads() -> int:
    """CPUs this process may run on (the kernels release the GIL, so threads share the work)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def slice_cuts(m: int) -> np.ndarray:
    """Where to cut ``m`` faces, a slice a thread (at most :data:`MAX_THREADS`; one below :data:`THREAD_FACES`)."""
    parts = min(threads(), MAX_THREADS) if m >= THREAD_FACES else 1
    return np.linspace(0, m, parts + 1).astype(int)


def in_threads(run, cuts: np.ndarray) -> list:
    """``run(a, b, k)`` for each slice ``k`` (faces ``a:b``) of ``cuts``, a thread each, and their
    results in slice order; an error in a thread is raised here (it must not become a wrong result).

    Python threads, not numba's parallel loops: numba's workqueue layer (where OpenMP and TBB
    are missing) aborts the process when two threads call a parallel kernel at once (a Dask
    worker's threads would), and a thread per slice costs about 0.1 ms.
    """
    if len(cuts) == 2:
        return [run(cuts[0], cuts[1], 0)]
    results, errors = [None] * (len(cuts) - 1), []

    def one(k: int) -> None:
        try:
            results[k] = run(cuts[k], cuts[k + 1], k)
        except BaseException as exc:  # noqa: BLE001 (raised again below)
            errors.append(exc)

    workers = [threading.Thread(target=one, args=(k,)) for k in range(1, len(results))]
    for w in workers:
        w.start()
    one(0)
    for w in workers:
        w.join()
    if errors:
        raise errors[0]
    return results


def angle_loss_threaded(kernels, P, F, theta0, spec, gradient, G, det, c2) -> float:
    """:func:`angle_loss` in threads (:func:`in_threads`), each slice with its own gradient, summed."""
    cuts = slice_cuts(len(F))
    if len(cuts) == 2:
        return kernels.angle_loss(P, F, theta0, *spec, gradient, G, det, c2)
    Gs = [G] + [np.zeros_like(G) for _ in range(len(cuts) - 2)]

    def run(a: int, b: int, k: int) -> float:
        return kernels.angle_loss(P, F[a:b], theta0[a:b], *spec, gradient, Gs[k], det[a:b], c2[a:b])

    totals = in_threads(run, cuts)
    for Gk in Gs[1:]:
        G += Gk
    return sum(totals)


#: Each kernel's types, as numba.pycc declares them (C-contiguous arrays): the ahead-of-time build's
#: (:mod:`conformap._compiled.aot`), whose functions take only these; a call of other types goes to numba's JIT.
SIGNATURES = {
    "angle_loss": "f8(f8[:,::1], i8[:,::1], f8[:,::1], i8, f8, f8, f8, b1, f8[:,::1], f8[::1], f8[::1])",
    "orientation_cubic": "void(f8[:,::1], f8[:,::1], i8[:,::1], f8[:,::1])",
    "tangent": "void(f8[:,::1], f8[:,::1], f8[:,::1])",
    "retract": "void(f8[:,::1], f8, f8[:,::1], f8[:,::1])",
    "gauge_sums": "void(f8[:,::1], f8[:,::1], f8[::1])",
    "gauge_apply": "void(f8[:,::1], f8[:,::1], f8[::1], f8[::1], f8[:,::1])",
    "keeps_orientation": "b1(f8[:,::1], f8)",
    "axpy": "void(f8, f8[:,::1], f8[:,::1])",
    "pair_back": "f8(f8[:,::1], f8[:,::1], f8[:,::1], f8, f8[:,::1], f8[:,::1])",
    "pair_forward": "void(f8[:,::1], f8[:,::1], f8, f8, f8[:,::1])",
    "lower_quadratic": "f8(i4[::1], i4[::1], f8[::1], f8[:,::1])",
    "corner_products": "void(f8[:,::1], i8[:,::1], f8[:,::1], f8[:,::1])",
    "solid_angles": "void(f8[:,::1], i8[:,::1], f8[::1])",
    "triple_products": "void(f8[:,::1], i8[:,::1], f8[::1], f8[::1])",
    "zero_area": "void(f8[:,::1], i8[:,::1], f8, b1[::1])",
    "double_areas": "void(f8[:,::1], i8[:,::1], f8[::1])",
    "signed_volume": "f8(f8[:,::1], i8[:,::1], f8[::1])",
    "counting_order": "void(i8[::1], i8, i8[::1], i8[::1])",
    "runs": "i8(i8[::1], i8[::1], i8[::1], i8[::1], i8[:,::1], i8[::1])",
    "first_of_runs": "void(i8[:,::1], i8[::1], i8[::1])",
    "component_roots": "void(i8[::1], i8[::1], i8[::1])",
    "both_ways": "void(i8[::1], i8[::1], i8[::1], i8[::1])",
    "nested_dissection": "void(f8[:,::1], i8[::1], i8[::1], i8, i8[::1])",
    "corner_sum_codes": "void(f8[:,::1], i8[:,::1], f8[::1], f8, f8, u8[::1])",
    "first_use": "i8(i8[:,::1], b1[::1], i8[::1])",
    "trade_gradients": "void(f8[:,::1], i8[:,::1], f8[::1], f8[:,:,:,::1])",
    "normal_blocks": "void(f8[:,:,:,::1], i8[:,::1], f8[:,:,::1], f8[:,::1], f8[:,::1], f8[:,::1], f8[:,:,::1])",
    "rasterise": "void(f8[:,::1], i8[:,::1], i8, i8, b1, f8, i8[::1], f8[:,::1], f8[::1])",
    "texel_values": "void(i8[::1], f8[:,::1], i8[:,::1], f8[:,::1], f8[:,::1])",
}


@functools.cache  # loaded once per process (read-only afterwards)
def _built() -> SimpleNamespace | None:
    return _aot.load(SIGNATURES, _jit)  # (no numba imported: see conformap._compiled.aot)


@functools.cache  # (as _built)
def _compile() -> SimpleNamespace | None:
    kernels = _built()
    if kernels is not None:
        return kernels
    if installed("numba") is None:
        return None
    return SimpleNamespace(**{name: _jit(name) for name in SIGNATURES})


def _function(name: str):
    """The plain Python kernel ``name``: this module's, or the combinatorics'
    (:mod:`conformap._compiled.mesh_kernels`)."""
    return globals()[name] if name in globals() else getattr(mesh_kernels, name)


@functools.cache  # compiled once per process, at its first call (cached beside the module)
def _jit(name: str):
    """numba's JIT-compiled kernel ``name`` (the plain Python function where numba is missing)."""
    numba = installed("numba")
    kernel = _function(name)
    return kernel if numba is None else numba.njit(cache=True, nogil=True, error_model=_aot.ERROR_MODEL)(kernel)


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
        s0 = s1 = s2 = 0.0
        a0 = np.arctan2(area2, d0)
        a1 = np.arctan2(area2, d1)
        for k in range(3):
            # (a chord triangle is flat: its third angle is pi less the other two, one arctan2 fewer)
            e = (a0 if k == 0 else (a1 if k == 1 else np.pi - a0 - a1)) - theta0[f, k]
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


# Vertex-wise kernels of the refinement's step (numpy's row-wise arithmetic on (n, 3) arrays is
# strided).


def tangent(X, P, out):
    """``out = X - (X . p) p`` row by row (:func:`conformap.refine._tangent`)."""
    for i in range(X.shape[0]):
        d = X[i, 0] * P[i, 0] + X[i, 1] * P[i, 1] + X[i, 2] * P[i, 2]
        out[i, 0] = X[i, 0] - d * P[i, 0]
        out[i, 1] = X[i, 1] - d * P[i, 1]
        out[i, 2] = X[i, 2] - d * P[i, 2]


def retract(P, t, D, out):
    """``out`` = the rows of ``P + t D`` normalised to unit length."""
    for i in range(P.shape[0]):
        x, y, z = P[i, 0] + t * D[i, 0], P[i, 1] + t * D[i, 1], P[i, 2] + t * D[i, 2]
        r = 1.0 / np.sqrt(x * x + y * y + z * z)
        out[i, 0], out[i, 1], out[i, 2] = x * r, y * r, z * r


def gauge_sums(X, P, out):
    """The sums :func:`conformap.refine._mobius_free` needs, into ``out`` (18,): ``P^T P`` (9, row
    major), ``sum p`` (3), ``sum X x p`` (3) and ``sum X - (X . p) p`` (3)."""
    for k in range(18):
        out[k] = 0.0
    for i in range(X.shape[0]):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        x, y, z = X[i, 0], X[i, 1], X[i, 2]
        out[0] += px * px
        out[1] += px * py
        out[2] += px * pz
        out[4] += py * py
        out[5] += py * pz
        out[8] += pz * pz
        out[9] += px
        out[10] += py
        out[11] += pz
        out[12] += y * pz - z * py
        out[13] += z * px - x * pz
        out[14] += x * py - y * px
        d = x * px + y * py + z * pz
        out[15] += x - d * px
        out[16] += y - d * py
        out[17] += z - d * pz
    out[3], out[6], out[7] = out[1], out[2], out[5]


def gauge_apply(X, P, rot, dil, out):
    """``out = X - p x rot - (dil - (p . dil) p)`` row by row (the end of ``_mobius_free``)."""
    for i in range(X.shape[0]):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        d = px * dil[0] + py * dil[1] + pz * dil[2]
        out[i, 0] = X[i, 0] - (py * rot[2] - pz * rot[1]) - (dil[0] - d * px)
        out[i, 1] = X[i, 1] - (pz * rot[0] - px * rot[2]) - (dil[1] - d * py)
        out[i, 2] = X[i, 2] - (px * rot[1] - py * rot[0]) - (dil[2] - d * pz)


def keeps_orientation(cubic, t):
    """Whether every face's orientation cubic stays positive at ``t`` (NaN counts as no)."""
    for f in range(cubic.shape[1]):
        if not cubic[0, f] + t * (cubic[1, f] + t * (cubic[2, f] + t * cubic[3, f])) > 0:
            return False
    return True


def axpy(a, X, Y):
    """``Y += a X`` in place, row by row."""
    for i in range(Y.shape[0]):
        Y[i, 0] += a * X[i, 0]
        Y[i, 1] += a * X[i, 1]
        Y[i, 2] += a * X[i, 2]


def pair_back(S, Y, Z, rho, Q, U):
    """One pair of the L-BFGS first loop (:func:`conformap.refine._lbfgs_direction`): ``a = rho s.q``,
    ``q -= a y``, ``u -= a z`` in place; returns ``a``."""
    d = 0.0
    for i in range(S.shape[0]):
        d += S[i, 0] * Q[i, 0] + S[i, 1] * Q[i, 1] + S[i, 2] * Q[i, 2]
    a = rho * d
    for i in range(Q.shape[0]):
        Q[i, 0] -= a * Y[i, 0]
        Q[i, 1] -= a * Y[i, 1]
        Q[i, 2] -= a * Y[i, 2]
        U[i, 0] -= a * Z[i, 0]
        U[i, 1] -= a * Z[i, 1]
        U[i, 2] -= a * Z[i, 2]
    return a


def pair_forward(Y, S, rho, a, R):
    """One pair of the L-BFGS second loop: ``R += (a - rho y.r) s`` in place."""
    d = 0.0
    for i in range(Y.shape[0]):
        d += Y[i, 0] * R[i, 0] + Y[i, 1] * R[i, 1] + Y[i, 2] * R[i, 2]
    c = a - rho * d
    for i in range(R.shape[0]):
        R[i, 0] += c * S[i, 0]
        R[i, 1] += c * S[i, 1]
        R[i, 2] += c * S[i, 2]


def lower_quadratic(indptr, indices, data, X):
    """``sum_j X[:, j] . A X[:, j]`` of an (n, 3) ``X`` for the symmetric ``A`` whose lower triangle (CSC) is
    given, in one pass over it."""
    total = 0.0
    for j in range(X.shape[0]):
        for p in range(indptr[j], indptr[j + 1]):
            i = indices[p]
            v = data[p] * (X[i, 0] * X[j, 0] + X[i, 1] * X[j, 1] + X[i, 2] * X[j, 2])
            total += v if i == j else 2.0 * v
    return total


# Face-wise geometry of the checks and the figures (the same formulas as :mod:`conformap.mesh.geometry`
# and :mod:`conformap.mesh.distortion`, in one pass without gathered copies).


def corner_products(V, F, dot, cross):
    """:func:`conformap.mesh.geometry.corner_products` face by face, into ``dot`` and ``cross`` (m, 3)."""
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        e0x, e0y, e0z = V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]
        e1x, e1y, e1z = V[i2, 0] - V[i1, 0], V[i2, 1] - V[i1, 1], V[i2, 2] - V[i1, 2]
        e2x, e2y, e2z = V[i0, 0] - V[i2, 0], V[i0, 1] - V[i2, 1], V[i0, 2] - V[i2, 2]
        dot[f, 0] = 0.0 - (e0x * e2x + e0y * e2y + e0z * e2z)
        dot[f, 1] = 0.0 - (e1x * e0x + e1y * e0y + e1z * e0z)
        dot[f, 2] = 0.0 - (e2x * e1x + e2y * e1y + e2z * e1z)
        cx, cy, cz = e0y * e2z - e0z * e2y, e0z * e2x - e0x * e2z, e0x * e2y - e0y * e2x
        c = np.sqrt(cx * cx + cy * cy + cz * cz)
        cross[f, 0] = c
        cross[f, 1] = c
        cross[f, 2] = c


def double_areas(V, F, out):
    """Twice each face's area, ``|(p2 - p1) x (p0 - p2)|`` as :func:`conformap.mesh.geometry.face_areas`,
    into ``out``."""
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        ax, ay, az = V[i2, 0] - V[i1, 0], V[i2, 1] - V[i1, 1], V[i2, 2] - V[i1, 2]
        bx, by, bz = V[i0, 0] - V[i2, 0], V[i0, 1] - V[i2, 1], V[i0, 2] - V[i2, 2]
        cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        out[f] = np.sqrt(cx * cx + cy * cy + cz * cz)


def zero_area(V, F, eps, out):
    """:func:`conformap.mesh.geometry.zero_area_faces` face by face, into ``out`` (m,) bool."""
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        e0x, e0y, e0z = V[i2, 0] - V[i1, 0], V[i2, 1] - V[i1, 1], V[i2, 2] - V[i1, 2]
        e1x, e1y, e1z = V[i0, 0] - V[i2, 0], V[i0, 1] - V[i2, 1], V[i0, 2] - V[i2, 2]
        e2x, e2y, e2z = V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]
        longest = max(
            max(e0x * e0x + e0y * e0y + e0z * e0z, e1x * e1x + e1y * e1y + e1z * e1z), e2x * e2x + e2y * e2y + e2z * e2z
        )
        cx, cy, cz = e0y * e1z - e0z * e1y, e0z * e1x - e0x * e1z, e0x * e1y - e0y * e1x
        out[f] = np.sqrt(cx * cx + cy * cy + cz * cz) <= eps * longest


def signed_volume(V, F, c):
    """Six times :func:`conformap.mesh.geometry.signed_volume`, about the point ``c``."""
    total = 0.0
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        ax, ay, az = V[i0, 0] - c[0], V[i0, 1] - c[1], V[i0, 2] - c[2]
        bx, by, bz = V[i1, 0] - c[0], V[i1, 1] - c[1], V[i1, 2] - c[2]
        dx, dy, dz = V[i2, 0] - c[0], V[i2, 1] - c[1], V[i2, 2] - c[2]
        total += ax * (by * dz - bz * dy) + ay * (bz * dx - bx * dz) + az * (bx * dy - by * dx)
    return total


def solid_angles(S, F, out):
    """:func:`conformap.mesh.distortion.solid_angles` face by face, into ``out`` (m,)."""
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        ax, ay, az = S[i0, 0], S[i0, 1], S[i0, 2]
        bx, by, bz = S[i1, 0], S[i1, 1], S[i1, 2]
        cx, cy, cz = S[i2, 0], S[i2, 1], S[i2, 2]
        ux, uy, uz = bx - ax, by - ay, bz - az
        wx, wy, wz = cx - ax, cy - ay, cz - az
        det = ax * (uy * wz - uz * wy) + ay * (uz * wx - ux * wz) + az * (ux * wy - uy * wx)
        den = 1.0 + (ax * bx + ay * by + az * bz) + (bx * cx + by * cy + bz * cz) + (cx * ax + cy * ay + cz * az)
        out[f] = 2.0 * np.arctan2(det, den)


def triple_products(P, F, det, permanent):
    """:func:`conformap.mesh.geometry.orientation`'s floating-point filter face by face: ``det(a, b, c)``
    summed as there, and its permanent (the sum of its six terms' absolute values), into ``det`` and
    ``permanent`` (m,)."""
    for f in range(F.shape[0]):
        i0, i1, i2 = F[f, 0], F[f, 1], F[f, 2]
        ax, ay, az = P[i0, 0], P[i0, 1], P[i0, 2]
        bx, by, bz = P[i1, 0], P[i1, 1], P[i1, 2]
        cx, cy, cz = P[i2, 0], P[i2, 1], P[i2, 2]
        p0, q0, p1, q1, p2, q2 = by * cz, bz * cy, bz * cx, bx * cz, bx * cy, by * cx
        det[f] = ((0.0 + ax * (p0 - q0)) + ay * (p1 - q1)) + az * (p2 - q2)
        permanent[f] = ((0.0 + abs(ax) * (abs(p0) + abs(q0))) + abs(ay) * (abs(p1) + abs(q1))) + abs(az) * (
            abs(p2) + abs(q2)
        )


def trade_gradients(P, F, w, G):
    """The gradients of the trade's residual rows in each face's corners' points into ``G`` (m, R, 3, 3),
    ``_gradients``' formulas in :mod:`conformap.refine.tradeoff`: three corner angles, the log area,
    then (``R`` 7) three edge lengths; ``w`` the square roots of their weights."""
    tiny = np.finfo(np.float64).tiny
    p = np.empty((3, 3))
    e = np.empty((3, 3))
    for f in range(F.shape[0]):
        for k in range(3):
            for x in range(3):
                p[k, x] = P[F[f, k], x]
        for k in range(3):  # edge k from corner k to k + 1
            for x in range(3):
                e[k, x] = p[(k + 1) % 3, x] - p[k, x]
        # the normal (p1 - p0) x (p2 - p0) = e0 x (-e2), over its length
        cx = e[0, 2] * e[2, 1] - e[0, 1] * e[2, 2]
        cy = e[0, 0] * e[2, 2] - e[0, 2] * e[2, 0]
        cz = e[0, 1] * e[2, 0] - e[0, 0] * e[2, 1]
        c2 = max(np.sqrt(cx * cx + cy * cy + cz * cz), tiny)
        n = (cx / c2, cy / c2, cz / c2)
        G[f] = 0.0
        for k in range(3):  # edge k: (n x e_k) / |e_k|^2 in angle k (after it) and angle k + 1 (before it)
            a, b = k, (k + 1) % 3
            s = w[0] / (e[k, 0] * e[k, 0] + e[k, 1] * e[k, 1] + e[k, 2] * e[k, 2])
            gk = (
                s * (n[1] * e[k, 2] - n[2] * e[k, 1]),
                s * (n[2] * e[k, 0] - n[0] * e[k, 2]),
                s * (n[0] * e[k, 1] - n[1] * e[k, 0]),
            )
            for x in range(3):
                G[f, a, a, x] += gk[x]
                G[f, a, b, x] -= gk[x]
                G[f, b, b, x] += gk[x]
                G[f, b, a, x] -= gk[x]
        s = w[1] / (cx * p[0, 0] + cy * p[0, 1] + cz * p[0, 2])
        for k in range(3):  # d log det / d p_k = p_k+1 x p_k+2 / det
            u, v = (k + 1) % 3, (k + 2) % 3
            G[f, 3, k, 0] = s * (p[u, 1] * p[v, 2] - p[u, 2] * p[v, 1])
            G[f, 3, k, 1] = s * (p[u, 2] * p[v, 0] - p[u, 0] * p[v, 2])
            G[f, 3, k, 2] = s * (p[u, 0] * p[v, 1] - p[u, 1] * p[v, 0])
        for k in range(G.shape[1] - 4):  # d log |e_k| / d p_k+1 = e_k / |e_k|^2, the opposite at p_k
            s = w[2] / (e[k, 0] * e[k, 0] + e[k, 1] * e[k, 1] + e[k, 2] * e[k, 2])
            for x in range(3):
                G[f, 4 + k, (k + 1) % 3, x] = s * e[k, x]
                G[f, 4 + k, k, x] = -s * e[k, x]


def normal_blocks(G, F, T, r, H, g, U):
    """The Gauss-Newton blocks of :mod:`conformap.refine.tradeoff` face by face: each face's Jacobian
    ``J``, its rows' gradients ``G`` (m, R, 3, 3) in its corners' tangent frames ``T`` (n, 2, 3),
    into ``H`` (m, 21) the upper triangle of ``J^T J`` row by row, ``g`` (m, 6) ``J^T r`` and ``U``
    (m, 2, 6) the area row and the sum of the length rows (rows 4 on)."""
    rows = r.shape[1]
    J = np.empty((rows, 6))
    for f in range(r.shape[0]):
        for a in range(rows):
            for k in range(3):
                v = F[f, k]
                for c in range(2):
                    t = T[v, c]
                    J[a, 2 * k + c] = G[f, a, k, 0] * t[0] + G[f, a, k, 1] * t[1] + G[f, a, k, 2] * t[2]
        q = 0
        for i in range(6):
            for j in range(i, 6):
                acc = 0.0
                for a in range(rows):
                    acc += J[a, i] * J[a, j]
                H[f, q] = acc
                q += 1
            acc = 0.0
            for a in range(rows):
                acc += J[a, i] * r[f, a]
            g[f, i] = acc
            U[f, 0, i] = J[3, i]
            acc = 0.0
            for a in range(4, rows):
                acc += J[a, i]
            U[f, 1, i] = acc


def rasterise(X, F, width, height, wrap, slack, face, bary, best):
    """:func:`conformap.texture.raster.rasterise` triangle by triangle: ``X`` (k, 2) the texel-index
    coordinates, into ``face`` (h w,), ``bary`` (h w, 3) and ``best`` (h w,) the deepest cover of
    each texel (ties: the lower face), the same arithmetic as the numpy code's."""
    for f in range(F.shape[0]):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        ax, ay = X[a, 0], X[a, 1]
        e00, e01 = X[b, 0] - ax, X[c, 0] - ax
        e10, e11 = X[b, 1] - ay, X[c, 1] - ay
        det = e00 * e11 - e01 * e10
        if not abs(det) > 1e-300:
            continue
        i00, i01, i10, i11 = e11 / det, -e01 / det, -e10 / det, e00 / det
        x0 = int(np.ceil(min(ax, X[b, 0], X[c, 0])))
        x1 = int(np.floor(max(ax, X[b, 0], X[c, 0])))
        y0 = max(int(np.ceil(min(ay, X[b, 1], X[c, 1]))), 0)
        y1 = min(int(np.floor(max(ay, X[b, 1], X[c, 1]))), height - 1)
        if not wrap:
            x0, x1 = max(x0, 0), min(x1, width - 1)
        for row in range(y0, y1 + 1):
            dy = row - ay
            for col in range(x0, x1 + 1):
                dx = col - ax
                l1 = i00 * dx + i01 * dy
                l2 = i10 * dx + i11 * dy
                l0 = 1.0 - (l1 + l2)
                depth = min(l0, min(l1, l2))
                if depth < -slack:
                    continue
                t = row * width + (col % width)
                if depth > best[t] or (depth == best[t] and f < face[t]):
                    best[t] = depth
                    face[t] = f
                    bary[t, 0] = min(max(l0, 0.0), 1.0)
                    bary[t, 1] = min(max(l1, 0.0), 1.0)
                    bary[t, 2] = min(max(l2, 0.0), 1.0)


def texel_values(face, bary, F, values, out):
    """:meth:`conformap.texture.raster.TexelCover.interpolate` texel by texel: the rows of ``values``
    (k, c) at each texel of ``face`` (t,) (-1: none, left 0) by its ``bary`` (t, 3), into ``out`` (t, c)."""
    for t in range(face.shape[0]):
        f = face[t]
        if f < 0:
            continue
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        w0, w1, w2 = bary[t, 0], bary[t, 1], bary[t, 2]
        for j in range(values.shape[1]):
            out[t, j] = w0 * values[a, j] + w1 * values[b, j] + w2 * values[c, j]


def build_module(outdir: str, name: str) -> None:
    """Build these kernels ahead of time into the module ``name`` in ``outdir`` (run in a child process
    by :mod:`conformap._compiled.aot`)."""

    _aot.build(outdir, name, SIGNATURES, SimpleNamespace(**{k: _function(k) for k in SIGNATURES}))
