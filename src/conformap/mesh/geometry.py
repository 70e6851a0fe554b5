"""Geometry primitives of a triangle mesh: edge vectors, areas, shape quality, volume.

Plain arrays in and out (``V`` float (n, 3), ``F`` int (m, 3)); nothing here checks the
mesh (that is :mod:`conformap.mesh.checks`) or changes it."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from conformap import _tol
from conformap._numeric import cross_rows, dot_rows
from conformap.backend import resolve_backend


def unit_scale(V: np.ndarray) -> np.ndarray:
    """``V`` divided by the power of two nearest above its largest ``|coordinate|``: exact, no rounding.

    Every quantity conformap computes from a surface is scale-invariant (angles, area shares, the
    map), but squares of coordinates near 1e160 overflow and those of 1e-100 underflow, making a
    valid mesh look degenerate. Scaling by a power of two changes no digit (where the unscaled mesh neither
    overflows nor underflows, every result is bit for bit the same); non-finite or all-zero input
    is returned as it is.

    Parameters
    ----------
    V : (n, 3) float array

    Returns
    -------
    (n, 3) float array with largest ``|coordinate|`` in [0.5, 1)

    Examples
    --------
    >>> import numpy as np
    >>> bool(unit_scale(np.array([[3e200, 0.0, -1e200]])).max() < 1.0)
    True
    >>> bool(np.all(unit_scale(np.array([[0.75, 0.5, 0.0]])) == [[0.75, 0.5, 0.0]]))
    True
    """
    V = np.asarray(V, dtype=float)
    big = float(np.max(np.abs(V))) if V.size else 0.0
    if not np.isfinite(big) or big == 0.0:
        return V
    _, e = np.frexp(big)
    return np.ldexp(V, -int(e)) if e else V


def zero_area_faces(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Faces whose doubled area is at the level of rounding (the checks' ``DegenerateFaceError``), (m,) bool."""
    kernels = resolve_backend().faces(len(F))
    if kernels is not None:  # (one pass, no (m, 3) gathers)
        out = np.empty(len(F), dtype=bool)
        kernels.zero_area(np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(F), _tol.DEGENERATE_AREA_EPS, out)
        return out
    e0, e1, e2 = opposite_edges(V, F)
    longest = np.maximum(np.maximum(dot_rows(e0, e0), dot_rows(e1, e1)), dot_rows(e2, e2))
    return double_areas(e0, e1) <= _tol.DEGENERATE_AREA_EPS * longest


def edge_vectors(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The edge opposite each corner, oriented along the face.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    Ev : (m, 3, 3) float array
        ``Ev[f, k] = V[F[f, k+2]] - V[F[f, k+1]]`` (indices mod 3).
    """
    return np.stack(opposite_edges(V, F), axis=1)


def opposite_edges(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`edge_vectors` as three (m, 3) arrays, the edges opposite corners 0, 1 and 2.

    The corners are gathered by ``np.take`` on contiguous index columns (faster than
    ``V[F[:, k]]``), with no (m, 3, 3) rolls.
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    cols = np.ascontiguousarray(F.T)
    p0, p1, p2 = (np.take(V, cols[k], axis=0) for k in range(3))
    return p2 - p1, p0 - p2, p1 - p0


def double_areas(e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """Twice the triangle areas from two of each face's edges, (m, 3) each (e.g. ``Ev[:, 0], Ev[:, 1]``)."""
    c = cross_rows(e0, e1)
    return np.sqrt(dot_rows(c, c))


def corner_products(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dot and cross-product norm of the two edges leaving each corner.

    With ``u, w`` the edges from corner ``k`` to the next and the previous corner,
    the angle there is ``atan2(|u x w|, u . w)`` and its cotangent ``u . w / |u x w|``.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    dot, cross : (m, 3) float arrays
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    kernels = resolve_backend().faces(len(F))
    if kernels is not None:
        dot, cross = np.empty((len(F), 3)), np.empty((len(F), 3))
        kernels.corner_products(np.ascontiguousarray(V), np.ascontiguousarray(F), dot, cross)
        return dot, cross
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e0, e1, e2 = p1 - p0, p2 - p1, p0 - p2  # edge k runs from corner k to k + 1
    dot = np.empty((len(F), 3))
    for k, (u, w) in enumerate(((e0, e2), (e1, e0), (e2, e1))):
        dot[:, k] = 0.0 - dot_rows(u, w)  # (not -x: no -0.0 for a right angle)
    # |u x w| is twice the area at every corner: one cross product, not three (5x faster on 300k faces)
    c = cross_rows(e0, e2)
    cross = np.sqrt(dot_rows(c, c))
    return dot, np.broadcast_to(cross[:, None], dot.shape).copy()


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit vertex normals: the sum of the incident faces' area-weighted normals (outward for outward ``F``).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    N : (n, 3) float array (0 at a vertex of no face)

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.icosphere(3)
    >>> bool(np.min(np.sum(vertex_normals(V, F) * V, axis=1)) > 0.999)
    True
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])  # area-weighted face normals
    N = np.stack([np.bincount(F.ravel(), np.repeat(cross[:, d], 3), len(V)) for d in range(3)], axis=1)
    return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), np.finfo(float).tiny)


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Areas of the triangles.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    A : (m,) float array
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    kernels = resolve_backend().faces(len(F)) if F.dtype == np.int64 else None
    if kernels is not None:  # (one pass, no gathered copies)
        out = np.empty(len(F))
        kernels.double_areas(np.ascontiguousarray(V), np.ascontiguousarray(F), out)
        return 0.5 * out
    # Only two edges are needed: gathering them directly halves the cost (a hot loop in mobius).
    p1, p2 = V[F[:, 1]], V[F[:, 2]]
    return 0.5 * double_areas(p2 - p1, V[F[:, 0]] - p2)


def shape_quality(V: np.ndarray, F: np.ndarray, return_areas: bool = False):
    """Triangle shape quality ``4 sqrt(3) A / (l1^2 + l2^2 + l3^2)``: 1 equilateral, 0 degenerate.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    return_areas : bool
        Also return the areas ``A`` (those of :func:`face_areas`, from the same edges).

    Returns
    -------
    q : (m,) float array in [0, 1]
    A : (m,) float array, with ``return_areas``
    """
    e0, e1, e2 = opposite_edges(V, F)
    twice = double_areas(e0, e1)
    q = 2.0 * np.sqrt(3.0) * twice / (dot_rows(e0, e0) + dot_rows(e1, e1) + dot_rows(e2, e2))
    return (q, 0.5 * twice) if return_areas else q


def vertex_areas(V: np.ndarray, F: np.ndarray, areas: np.ndarray | None = None) -> np.ndarray:
    """Barycentric vertex areas: a third of the area of each incident face.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    areas : (m,) float array, optional
        :func:`face_areas` of ``V`` and ``F``, where the caller has them.

    Returns
    -------
    a : (n,) float array, summing to the surface area
    """
    A = face_areas(V, F) if areas is None else areas
    return np.bincount(np.asarray(F).ravel(), weights=np.repeat(A / 3.0, 3), minlength=len(V))


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Signed volume enclosed by a closed, consistently oriented mesh (positive: outward normals).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    """
    V = np.asarray(V, dtype=float)
    F = np.asarray(F)
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    c = V[used].mean(axis=0)  # about the centroid, to avoid cancellation far from 0
    kernels = resolve_backend().faces(len(F))
    if kernels is not None:  # (one pass, no gathered copies)
        return float(kernels.signed_volume(np.ascontiguousarray(V), np.ascontiguousarray(F), c) / 6.0)
    a, b, d = V[F[:, 0]] - c, V[F[:, 1]] - c, V[F[:, 2]] - c
    return float(dot_rows(a, cross_rows(b, d)).sum() / 6.0)


#: Bound on the rounding error of a floating-point triple product relative to its permanent
#: (the sum of the absolute values of its six terms): three roundings of products and two of sums
#: each cost at most one unit in the last place; 8 leaves a margin.
_ORIENT_ERROR = 8.0 * np.finfo(float).eps


#: And the absolute error of an underflow (a subnormal product), at most one for each product
#: (times the largest ``|a|_1`` of any point: a bound for every face at once).
_UNDERFLOW = 16.0 * np.finfo(float).smallest_subnormal


def orientation(P: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The exact sign of ``det(a, b, c)`` for each triangle ``(a, b, c)`` of points ``P``.

    The one orientation test of conformap: a triangle of a map to the sphere keeps its
    orientation when its chord triangle turns counter-clockwise seen from outside, ``det > 0``;
    every other triangle (``det <= 0``, collapsed ones and those whose three points lie on a
    great circle included) is flipped. The sign is that of the exact determinant of the
    floating-point coordinates: a floating-point evaluation where its error bound decides it,
    rational arithmetic for the few triangles it does not, so tiny and degenerate triangles get
    the right answer.

    Parameters
    ----------
    P : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    sign : (m,) int8 array of -1, 0 or +1

    Examples
    --------
    >>> S = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0]])
    >>> orientation(S, np.array([[0, 1, 2], [0, 2, 1], [0, 1, 3]])).tolist()
    [1, -1, 0]
    """
    P = np.asarray(P, dtype=float)
    F = np.asarray(F)
    kernels = resolve_backend().faces(len(F)) if F.dtype == np.int64 else None
    if kernels is not None:  # (the same sums in one pass, no gathered copies)
        P = np.ascontiguousarray(P)
        det, permanent = np.empty(len(F)), np.empty(len(F))
        kernels.triple_products(P, np.ascontiguousarray(F), det, permanent)
    else:
        a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
        det = np.zeros(len(F))
        permanent = np.zeros(len(F))
        for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # a_i (b_j c_k - b_k c_j), summed
            p, q = b[:, j] * c[:, k], b[:, k] * c[:, j]
            det += a[:, i] * (p - q)
            permanent += np.abs(a[:, i]) * (np.abs(p) + np.abs(q))
    sign = np.sign(det).astype(np.int8)
    largest = float(np.abs(P).sum(axis=1).max()) if len(P) else 0.0
    bound = _ORIENT_ERROR * permanent + _UNDERFLOW * (1.0 + largest)
    unsure = np.flatnonzero(~(np.abs(det) > bound))
    for f in unsure:  # (rare: exact rationals of the float coordinates)
        x, y, z = ([Fraction(float(t)) for t in P[v]] for v in F[f])
        exact = (
            x[0] * (y[1] * z[2] - y[2] * z[1]) - x[1] * (y[0] * z[2] - y[2] * z[0]) + x[2] * (y[0] * z[1] - y[1] * z[0])
        )
        sign[f] = (exact > 0) - (exact < 0)
    return sign


def planar_orientation(w: np.ndarray, F: np.ndarray) -> np.ndarray:
    """:func:`orientation` of a planar map ``w`` (complex), each point lifted to ``(x, y, 1)``.

    ``det((x_a, y_a, 1), (x_b, y_b, 1), (x_c, y_c, 1))`` is twice the triangle's signed area, so the
    plane and the sphere share one exact test.

    Examples
    --------
    >>> planar_orientation(np.array([0, 1, 1j]), np.array([[0, 1, 2], [0, 2, 1]])).tolist()
    [1, -1]
    """
    w = np.asarray(w, dtype=complex)
    return orientation(np.column_stack([w.real, w.imag, np.ones(len(w))]), F)
