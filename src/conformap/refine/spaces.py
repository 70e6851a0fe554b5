"""Where the points move: the unit sphere (or a patch of it, its border held), tangent projections,
the orientation cubic of a step.

Each operation takes ``kernels``: the compiled kernels a refinement chose for its mesh
(:meth:`conformap.backend.Backend.faces` or ``points``), or None for numpy.
"""

from __future__ import annotations

import numpy as np

from conformap._numeric import cross_rows, dot_rows


def _orientation_cubic(P: np.ndarray, D: np.ndarray, F: np.ndarray, kernels=None) -> np.ndarray:
    """Coefficients ``c0..c3`` of ``det(p0 + t d0, p1 + t d1, p2 + t d2)`` per face, shape (4, m).

    Normalising the moved points scales each row by a positive number, so the sign of
    this cubic at ``t`` is the orientation of the face after a step of length ``t``:
    infeasible trial steps are rejected without evaluating the energy. Edge differences
    keep the sign of tiny triangles (``p0 . (p1 x p2)`` would lose it).
    """
    if kernels is not None:
        out = np.empty((4, len(F)))
        kernels.orientation_cubic(np.ascontiguousarray(P), np.ascontiguousarray(D), np.ascontiguousarray(F), out)
        return out
    cols = np.ascontiguousarray(F.T)
    a, b, c = (np.take(P, cols[k], axis=0) for k in range(3))
    da, db, dc = (np.take(D, cols[k], axis=0) for k in range(3))
    e1, e2, d1, d2 = b - a, c - a, db - da, dc - da
    n0 = cross_rows(e1, e2)
    n1 = cross_rows(d1, e2) + cross_rows(e1, d2)
    n2 = cross_rows(d1, d2)
    return np.stack(
        [dot_rows(a, n0), dot_rows(da, n0) + dot_rows(a, n1), dot_rows(da, n1) + dot_rows(a, n2), dot_rows(da, n2)]
    )


def _keeps_orientation(cubic: np.ndarray, t: float) -> np.ndarray:
    """Per face: does the :func:`_orientation_cubic` stay positive at step ``t``? (NaN counts as no.)"""
    c0, c1, c2, c3 = cubic
    return c0 + t * (c1 + t * (c2 + t * c3)) > 0


def _all_keep_orientation(cubic: np.ndarray, t: float, kernels=None) -> bool:
    """Does every face's :func:`_orientation_cubic` stay positive at step ``t``?"""
    if kernels is not None:
        return bool(kernels.keeps_orientation(cubic, t))
    return bool(np.all(_keeps_orientation(cubic, t)))


def _tangent(X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
    if kernels is not None:
        out = np.empty_like(P)
        kernels.tangent(np.ascontiguousarray(X, dtype=float), np.ascontiguousarray(P), out)
        return out
    return X - dot_rows(X, P)[:, None] * P


class SphereSpace:
    """Where :func:`refine_angles` moves the points: the unit sphere, up to its Moebius motions.

    A space gives the steps' tangent part (``tangent``), the point a step lands on
    (``retract``) and the step without its gauge motions (``gauge_free``). The planar maps of
    :mod:`conformap.maps.disk` give their own (points ``(x, y, 1)``, on which the chord triangles'
    angles and ``det(p0, p1, p2)`` are the plane's), so one refinement serves every target.
    """

    @staticmethod
    def tangent(X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
        return _tangent(X, P, kernels)

    @staticmethod
    def retract(P: np.ndarray, t: float, D: np.ndarray, kernels=None) -> np.ndarray:
        """Where a step ``t D`` from ``P`` lands: ``P + t D`` back on the sphere."""
        if kernels is not None:
            out = np.empty_like(P)
            kernels.retract(np.ascontiguousarray(P), t, np.ascontiguousarray(D, dtype=float), out)
            return out
        Q = P + t * D
        return Q / np.sqrt(dot_rows(Q, Q))[:, None]

    @staticmethod
    def gauge_free(X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
        return _mobius_free(X, P, kernels)


SPHERE = SphereSpace()


class PatchSpace(SphereSpace):
    """A space whose ``held`` points stay where they are: a patch refined inside a fixed border.

    Its steps are ``base``'s with the held rows zero; the held border pins the Moebius gauge,
    so no gauge motion is removed.

    Parameters
    ----------
    held : (n,) bool array
    base : SphereSpace
        Where the points move (default the unit sphere).
    """

    def __init__(self, held: np.ndarray, base: SphereSpace = SPHERE):
        self.held, self.base = np.asarray(held, dtype=bool), base

    def tangent(self, X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
        T = self.base.tangent(X, P, kernels)
        T[self.held] = 0.0
        return T

    def retract(self, P: np.ndarray, t: float, D: np.ndarray, kernels=None) -> np.ndarray:
        Q = self.base.retract(P, t, D, kernels)
        Q[self.held] = P[self.held]  # (exactly: a retraction of a zero step may round)
        return Q

    def gauge_free(self, X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
        return X


def _mobius_free(X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
    """Remove from a tangent field its part along the six infinitesimal Moebius motions.

    Rotations ``p x e`` and conformal dilations ``e - (e . p) p`` change the energy
    not at all or only a little; stepping along them would make the result drift
    with rounding, so the steps stay orthogonal to them.
    """
    # Least squares by the 6 x 6 normal equations, in closed form for unit vectors p: the
    # fields' products are (p x e_j).(p x e_k) = (e_j - p_j p).(e_k - p_k p) = delta_jk - p_j p_k
    # and (p x e_j).(e_k - p_k p) = eps_jkl p_l; their products with X are X x p and X's tangent
    # part. No (3n, 6) matrix is built.
    if kernels is not None:  # (the same sums in one pass)
        X = np.ascontiguousarray(X, dtype=float)
        sums = np.empty(18)
        kernels.gauge_sums(X, P, sums)
        PtP, s, rhs = sums[:9].reshape(3, 3), sums[9:12], sums[12:]
    else:
        PtP, s = np.einsum("ij,ik->jk", P, P), P.sum(axis=0)  # (not BLAS: see _dot)
        rhs = np.concatenate([cross_rows(X, P).sum(axis=0), _tangent(X, P).sum(axis=0)])
    # [[M, C], [C.T, M]] with M = n I - P^T P and C = [s]x, from Python floats (np.block of the
    # blocks would cost a small mesh's step more than its arithmetic)
    (a, b, c), (d, e, f), (g, h, i) = PtP.tolist()
    x, y, z = s.tolist()
    n = float(len(P))
    A = np.array(
        [
            [n - a, -b, -c, 0.0, z, -y],
            [-d, n - e, -f, -z, 0.0, x],
            [-g, -h, n - i, y, -x, 0.0],
            [0.0, -z, y, n - a, -b, -c],
            [z, 0.0, -x, -d, n - e, -f],
            [-y, x, 0.0, -g, -h, n - i],
        ]
    )
    c = np.linalg.solve(A, rhs)
    rot, dil = c[:3], c[3:]
    if kernels is not None:
        out = np.empty_like(P)
        kernels.gauge_apply(X, P, rot, dil, out)
        return out
    return X - cross_rows(P, np.broadcast_to(rot, P.shape)) - (dil - (P @ dil)[:, None] * P)


def _c_arrays(arrays) -> bool:
    """Are these all C-contiguous, aligned, writeable float arrays (as the compiled kernels take them)?"""
    return all(a is not None and a.dtype == np.float64 and a.flags.carray for a in arrays)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """``sum(a * b)`` of (n, 3) arrays without the temporary product.

    Not BLAS's ``ddot``: OpenBLAS threads it from 10k entries, and its threads then wait on
    CHOLMOD's (another OpenBLAS, cvxopt's), still spinning after a solve.
    """
    return float(np.einsum("ij,ij->", a, b))


def _axpy(a: float, x: np.ndarray, y: np.ndarray, kernels=None) -> None:
    """``y += a x`` in place, without the temporary ``a x`` where the kernels are at hand."""
    if kernels is not None and y.flags.c_contiguous:
        kernels.axpy(a, np.ascontiguousarray(x, dtype=float), y)
    else:
        y += a * x
