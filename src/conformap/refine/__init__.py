"""Improve a bijective map to the sphere: repair flipped triangles, then lower the angle error.

The paper's harmonic map is conformal only in the limit of fine meshes: next to the
puncture, and wherever triangles are obtuse (negative cotangent weights), its
corner angles can be tens of degrees off, and a few triangles may fold over.
Two steps fix that, both working on the sphere positions directly:

* :func:`repair_flips` untangles folded triangles by re-solving a small patch
  around them with positive (clamped cotangent) weights, which by Tutte's theorem
  cannot fold, growing the patch until no triangle is flipped.
* :func:`refine_angles` then minimises the corner-angle error of the chord triangles,
  ``sum (theta' - theta)^2 (1 + (theta' - theta)^2 / tau^2)``, over the vertex
  positions on the unit sphere. Each step is preconditioned by a cotangent
  Laplacian scaled by the image size, and the line search refuses any step that
  would flip a triangle, so a bijective start stays bijective. The sign of each
  triangle along a step is a cubic in the step length (:func:`_orientation_cubic`),
  so infeasible trials cost no energy evaluation; when a near-degenerate triangle
  blocks a step, the step is also tried with that triangle's corners held still,
  which keeps input slivers from stalling the whole descent. ``loss`` replaces the
  squared error, e.g. by :func:`mean_error_loss` to lower the mean error itself.
"""

from __future__ import annotations

import functools
import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from conformap._compiled import kernels as _kernels
from conformap._numeric import cross_rows, dot_rows
from conformap.linalg.laplacian import LowerPattern, cotangents, edge_weight_laplacian
from conformap.linalg.solve import MultigridPreconditioner, SPDFactor
from conformap.mesh.distortion import corner_angles, flipped_faces
from conformap.mesh.geometry import component_labels, face_areas, faces_touching
from conformap.mesh.projection import inverse_stereographic, rotation_to_south, sphere_to_plane

__all__ = [
    "PolishInfo",
    "RefineInfo",
    "RepairInfo",
    "polish_worst",
    "refine_angles",
    "repair_flips",
    "angle_energy",
    "mean_error_loss",
    "log_area_energy",
    "SphereSpace",
]

#: Corner errors beyond this many radians are penalised quartically (keeps the worst corner down).
TAU = 0.2
#: Quartic guard of the last, mean-error refinement (:func:`mean_error_loss`), radians.
MEAN_TAU = 0.4
#: Cotangent weights are clamped to at least this in the repair patch and the preconditioner.
WEIGHT_FLOOR = 1e-3
#: ... and at most this (the cotangent of about 5.7 degrees).
WEIGHT_CAP = 10.0
#: Relative energy gain per step below which a refinement has converged.
REFINE_RTOL = 1e-5
#: Smoothing of ``|e|`` at zero in :func:`mean_error_loss` (radians) and of ``|log area ratio|``
#: in :func:`log_area_energy`: below these the losses are quadratic, so their gradients are smooth.
MEAN_EPS = 1e-3
AREA_EPS = 1e-2
#: The preconditioner's cotangent weights are at least this (obtuse corners would make it
#: indefinite), and its diagonal is lifted by this fraction (it is singular on the constants).
PRECOND_COT_FLOOR = 0.05
PRECOND_SHIFT = 1e-8
#: Line search: sufficient decrease (Armijo) and the shortest step tried, relative to a full one.
ARMIJO = 1e-4
MIN_STEP = 1e-12
#: Steps between refactorisations of the preconditioner (the image's triangle sizes drift slowly
#: once the gauge is fixed).
REFACTOR_EVERY = 25
#: An L-BFGS pair is kept only when ``y.s`` exceeds this times ``|y| |s|`` (positive curvature).
CURVATURE_RTOL = 1e-12
#: :func:`polish_worst`: faces whose worst corner is off by more than this many degrees, the
#: patch around them (edge rings), its steps, and how much it may raise the whole map's mean
#: angle error (a share of it) and still be kept. An absolute threshold polishes outliers only:
#: one relative to the map's own worst corner costs most meshes some of their mean.
POLISH_DEGREES = 40.0
POLISH_RINGS = 4
POLISH_STEPS = 20
POLISH_MEAN_SLACK = 1e-3
#: ... and no patch of more than this share of the vertices (that would be a refinement pass).
POLISH_MAX_SHARE = 0.5


@dataclass
class RefineInfo:
    """What :func:`refine_angles` did.

    Attributes
    ----------
    iterations : int
    energy_start, energy_end : float
        The angle energy before and after (radians squared, summed over corners).
    stopped : str
        ``"converged"``, ``"iterations"`` (the budget ran out) or ``"line search"``
        (no step lowered the energy without flipping a triangle).
    seconds : float
    """

    iterations: int
    energy_start: float
    energy_end: float
    stopped: str
    seconds: float


@dataclass
class PolishInfo:
    """What :func:`polish_worst` did.

    Attributes
    ----------
    faces : int
        Faces whose worst corner was off by more than the threshold.
    vertices : int
        Free vertices of the patch around them, refined (kept or not; 0 when none was).
    max_before, max_after : float
        The worst corner error in degrees before and after (the same when not kept).
    iterations : int
        Refinement steps taken on the patch.
    kept : bool
        Whether the polished patch was kept (its worst corner lower, the mean about the same).
    seconds : float
    """

    faces: int
    vertices: int
    max_before: float
    max_after: float
    iterations: int
    kept: bool
    seconds: float


@dataclass
class RepairInfo:
    """What :func:`repair_flips` did.

    Attributes
    ----------
    flipped_before, flipped_after : int
        Flipped triangles before and after.
    rings : int
        Size of the last patches tried, in edge rings around the flipped triangles.
    patch_vertices : int
        Vertices re-solved in the last round.
    seconds : float
    """

    flipped_before: int
    flipped_after: int
    rings: int
    patch_vertices: int
    seconds: float


def _corner_terms(P: np.ndarray, F: np.ndarray):
    """Edge vectors, chord-triangle normals, twice the areas and orientation determinants."""
    cols = np.ascontiguousarray(F.T)
    p = [np.take(P, cols[k], axis=0) for k in range(3)]  # (take: about 3x faster than P[F[:, k]])
    cross = cross_rows(p[1] - p[0], p[2] - p[0])
    det = dot_rows(cross, p[0])  # = det(p0, p1, p2), from exact edge differences
    c2 = np.sqrt(dot_rows(cross, cross))
    normal = cross / np.maximum(c2, np.finfo(float).tiny)[:, None]
    return p, normal, c2, det


def angle_energy(
    P: np.ndarray,
    F: np.ndarray,
    theta0: np.ndarray,
    tau: float = TAU,
    gradient: bool = False,
    loss: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    compiled: bool | None = None,
) -> tuple[float, np.ndarray | None, np.ndarray, np.ndarray]:
    """The refinement's objective: corner-angle error of the chord triangles.

    Parameters
    ----------
    P : (n, 3) float array of unit vectors
    F : (m, 3) int array
    theta0 : (m, 3) float array
        Target corner angles (those of the input surface), radians.
    tau : float
        Errors larger than ``tau`` radians are penalised quartically.
    gradient : bool
        Also return the gradient with respect to ``P``.
    loss : callable, optional
        ``loss(e) -> (values, derivatives)`` per corner, replacing the default
        ``e^2 (1 + e^2 / tau^2)`` (e.g. a smoothed ``|e|`` to minimise the mean error itself).
    compiled : bool, optional
        Sum with the compiled kernels (the ``fast`` extra, where installed) or with numpy; by
        default as :func:`conformap._compiled.kernels.available` chooses (every size with the kernels built
        ahead of time; numba's JIT-compiled ones from :data:`conformap._compiled.kernels.MIN_FACES` faces,
        where they repay importing numba).

    Returns
    -------
    E : float
        The loss summed over corners (default ``sum e^2 (1 + e^2 / tau^2)``), ``e`` the angle error.
    G : (n, 3) float array or None
    det : (m,) float array
        ``det(p0, p1, p2)`` per face, positive for a triangle that keeps its orientation.
    area2 : (m,) float array
        Twice the area of each chord triangle.

    Examples
    --------
    >>> from conformap import gallery
    >>> S, F = gallery.icosphere(1)
    >>> E, _, det, _ = angle_energy(S, F, corner_angles(S, F))
    >>> bool(E < 1e-20), bool((det > 0).all())
    (True, True)
    """
    kernels = _kernels.available(len(F)) if compiled is None else (_kernels.load() if compiled else None)
    spec = (0, tau, 0.0, 0.0) if loss is None else getattr(loss, "spec", None)
    if kernels is not None and spec is not None:  # the same sums, compiled (the fast extra)
        P = np.ascontiguousarray(P, dtype=float)
        G = np.zeros_like(P) if gradient else np.zeros((0, 3))
        det, c2 = np.empty(len(F)), np.empty(len(F))
        E = _kernels.angle_loss_threaded(
            kernels, P, np.ascontiguousarray(F), np.ascontiguousarray(theta0, dtype=float), spec, gradient, G, det, c2
        )
        return float(E), (G if gradient else None), det, c2
    p, normal, c2, det = _corner_terms(P, F)
    # Edge k runs from corner k to corner k + 1; corner k's angle lies between edge k and
    # the reversed edge k + 2 (the one arriving at k).
    edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]]
    values, slopes = [], []
    for k in range(3):
        e = np.arctan2(c2, -dot_rows(edges[k], edges[(k + 2) % 3])) - theta0[:, k]
        if loss is None:
            e2 = e * e
            value, de = e2 + e2 * e2 / tau**2, 2.0 * e + 4.0 * e * e2 / tau**2
        else:
            value, de = loss(e)
        values.append(float(np.sum(value)))
        slopes.append(de)
    E = float(sum(values))
    if not gradient:
        return E, None, det, c2
    # d(angle at k)/d p_(k+1) = -(n x e_k)/|e_k|^2, and the angle at k + 1 moves the same
    # edge's ends the other way: per edge, one in-plane vector weighted by the difference
    # of its two corners' slopes, added at its start and taken off at its end.
    grads = [np.zeros_like(p[0]) for _ in range(3)]
    for k in range(3):
        e = edges[k]
        g = ((slopes[k] - slopes[(k + 1) % 3]) / dot_rows(e, e))[:, None] * cross_rows(normal, e)
        grads[k] += g
        grads[(k + 1) % 3] -= g
    return E, _corner_sums(F, grads, len(P)), det, c2


def _corner_sums(F: np.ndarray, per_corner: list[np.ndarray], n: int) -> np.ndarray:
    """Sum per-corner vectors (a (m, 3) array for each of the three corners) onto the (n, 3) vertices."""
    idx = F.T.ravel()
    stacked = np.concatenate(per_corner)
    return np.stack([np.bincount(idx, stacked[:, d], n) for d in range(3)], axis=1)


def mean_error_loss(
    scale: float, tau: float = MEAN_TAU, eps: float = MEAN_EPS
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """A loss for :func:`angle_energy` aimed at the mean corner error, with a guard on the worst.

    ``scale (sqrt(e^2 + eps^2) - eps) + e^4 / tau^2``: a smoothed ``|e|`` (the measured
    mean error itself) plus the quartic penalty on large errors. With ``scale`` about
    twice the RMS error its gradient is that of ``e^2`` at typical errors, so the
    refinement's preconditioner keeps its step size.

    Parameters
    ----------
    scale : float
    tau : float
        Radians; errors beyond about ``(scale tau^2)^(1/3)`` are dominated by the quartic term.
    eps : float
        Radians; smoothing of ``|e|`` at zero.

    Returns
    -------
    loss : callable
        ``loss(e) -> (values, derivatives)``.

    Examples
    --------
    >>> import numpy as np
    >>> value, slope = mean_error_loss(0.1)(np.array([-0.05, 0.0, 0.05]))
    >>> bool(value[1] == 0 and slope[1] == 0 and value[0] == value[2] and slope[0] == -slope[2])
    True
    """

    def loss(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.sqrt(e * e + eps * eps)
        e3 = e * e * e
        return scale * (r - eps) + e3 * e / tau**2, scale * e / r + 4.0 * e3 / tau**2

    loss.spec = (1, tau, scale, eps)  # (the compiled kernel's form of this loss)
    return loss


def log_area_energy(
    P: np.ndarray, F: np.ndarray, share: np.ndarray, weight: float, eps: float = AREA_EPS, gradient: bool = False
) -> tuple[float, np.ndarray | None]:
    """Area distortion of the chord triangles: ``weight * sum sqrt(l^2 + eps^2) - eps``.

    ``l`` is each triangle's log area ratio, ``log(A / sum A) - log(share)``, so the sum
    is a smoothed ``m`` times the mean ``|log area ratio|`` that reports print.

    Parameters
    ----------
    P : (n, 3) float array of unit vectors
    F : (m, 3) int array
    share : (m,) float array
        Each input triangle's share of the input's area (sums to 1).
    weight, eps : float
    gradient : bool
        Also return the gradient with respect to ``P``.

    Returns
    -------
    E : float
    G : (n, 3) float array or None

    Examples
    --------
    >>> from conformap import gallery
    >>> from conformap.mesh.geometry import face_areas
    >>> S, F = gallery.icosphere(1)
    >>> a = face_areas(S, F)
    >>> E, _ = log_area_energy(S, F, a / a.sum(), 1.0)
    >>> bool(E < 1e-12)
    True
    """
    p, normal, c2, _ = _corner_terms(P, F)
    total = float(c2.sum())
    la = np.log(c2 / total) - np.log(share)
    r = np.sqrt(la * la + eps * eps)
    E = weight * float(np.sum(r - eps))
    if not gradient:
        return E, None
    w = weight * la / r  # dE / dl per face; dl = dA / A - d(sum A) / sum A
    coef = (w / c2 - w.sum() / total)[:, None]
    # d(twice the area)/d p_i = n x (p_k - p_j) for the corners i, j, k in order
    grads = [coef * cross_rows(normal, p[(k + 2) % 3] - p[(k + 1) % 3]) for k in range(3)]
    return E, _corner_sums(F, grads, len(P))


class PreconditionerSlot:
    """The refinement's preconditioner, kept between the passes over one mesh.

    Each pass refactorises it in place, so CHOLMOD's ordering and symbolic analysis of the
    mesh's edge pattern are done once per map, not once per pass (the brain: 0.14 s each), and
    given ``share`` (the map's factorisation of that pattern) not even once.

    Parameters
    ----------
    pattern : LowerPattern, optional
        The mesh's edge pattern, when the caller has it.
    share : SPDFactor, optional
        See :class:`conformap.linalg.solve.SPDFactor`.
    multigrid : bool
        A multigrid V-cycle (:class:`conformap.linalg.solve.MultigridPreconditioner`) in place of the
        factorisation, for maps with the ``"amg"`` solver.
    held : (n,) bool array, optional
        Vertices that do not move (:class:`PatchSpace`'s): their rows and columns are the
        identity's, so the preconditioner is the free vertices' Dirichlet problem.
    """

    def __init__(
        self,
        pattern: LowerPattern | None = None,
        share: SPDFactor | None = None,
        multigrid: bool = False,
        held: np.ndarray | None = None,
    ) -> None:
        self.factor: SPDFactor | MultigridPreconditioner | None = None
        self.pattern = pattern  # (the mesh's edges: each pass's weights fill it in)
        self.share = share  # (a factorisation of that pattern whose analysis to reuse: the map's)
        self.multigrid = multigrid
        self.held = held


def _preconditioner(F: np.ndarray, cot: np.ndarray, area2: np.ndarray, n: int, slot: PreconditionerSlot):
    """The preconditioner's factorisation, kept in ``slot``: the one there (this pass's, or an earlier
    pass's over the same mesh) is refactorised in place, which keeps CHOLMOD's ordering and analysis
    (same pattern: the mesh's edges)."""
    # The energy's Hessian scales like the mesh Laplacian divided by the image's triangle size.
    w = np.maximum(cot, PRECOND_COT_FLOOR) / np.maximum(area2, np.finfo(float).tiny)[:, None]
    if slot.pattern is None or slot.pattern.n != n:
        slot.pattern = LowerPattern(F, n)
    K = slot.pattern.lower(w, PRECOND_SHIFT)  # (its lower triangle, all CHOLMOD reads)
    if slot.held is not None:
        _hold_rows(K, slot.held)
    if slot.factor is None and slot.multigrid:
        slot.factor = MultigridPreconditioner.from_lower(K, "the refinement's preconditioner")
    elif slot.factor is None:
        slot.factor = SPDFactor.from_lower(K, "the refinement's preconditioner", share=slot.share)
    else:
        slot.factor.refactor_lower(K)
    return slot.factor


def _hold_rows(K: sp.csc_matrix, held: np.ndarray) -> None:
    """Make the rows and columns of ``held`` those of the identity in a lower triangle ``K`` (CSC,
    each column's diagonal stored first, as :class:`LowerPattern` gives it), in place.

    Free of its neighbours, the preconditioner is the free vertices' Dirichlet problem: with the
    held rows merely left out of the steps, the free ones next to them are solved as if their
    held neighbours could float along, and the steps shrink to nothing (the brain's patches
    around its worst corners: not a degree gained).
    """
    columns = np.repeat(np.arange(K.shape[1]), np.diff(K.indptr))
    K.data[held[K.indices] | held[columns]] = 0.0
    K.data[K.indptr[:-1][held]] = 1.0


def _orientation_cubic(P: np.ndarray, D: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Coefficients ``c0..c3`` of ``det(p0 + t d0, p1 + t d1, p2 + t d2)`` per face, shape (4, m).

    Normalising the moved points scales each row by a positive number, so the sign of
    this cubic at ``t`` is the orientation of the face after a step of length ``t``:
    infeasible trial steps are rejected without evaluating the energy. Edge differences
    keep the sign of tiny triangles (``p0 . (p1 x p2)`` would lose it).
    """
    kernels = _kernels.available(len(F))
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


def _all_keep_orientation(cubic: np.ndarray, t: float) -> bool:
    """Does every face's :func:`_orientation_cubic` stay positive at step ``t``?"""
    kernels = _kernels.available(cubic.shape[1])
    if kernels is not None:
        return bool(kernels.keeps_orientation(cubic, t))
    return bool(np.all(_keeps_orientation(cubic, t)))


def _tangent(X: np.ndarray, P: np.ndarray) -> np.ndarray:
    kernels = _kernels.available_points(len(P))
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
    def tangent(X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return _tangent(X, P)

    @staticmethod
    def retract(P: np.ndarray, t: float, D: np.ndarray) -> np.ndarray:
        """Where a step ``t D`` from ``P`` lands: ``P + t D`` back on the sphere."""
        kernels = _kernels.available_points(len(P))
        if kernels is not None:
            out = np.empty_like(P)
            kernels.retract(np.ascontiguousarray(P), t, np.ascontiguousarray(D, dtype=float), out)
            return out
        Q = P + t * D
        return Q / np.sqrt(dot_rows(Q, Q))[:, None]

    @staticmethod
    def gauge_free(X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return _mobius_free(X, P)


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

    def tangent(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        T = self.base.tangent(X, P)
        T[self.held] = 0.0
        return T

    def retract(self, P: np.ndarray, t: float, D: np.ndarray) -> np.ndarray:
        Q = self.base.retract(P, t, D)
        Q[self.held] = P[self.held]  # (exactly: a retraction of a zero step may round)
        return Q

    def gauge_free(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return X


def _mobius_free(X: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Remove from a tangent field its part along the six infinitesimal Moebius motions.

    Rotations ``p x e`` and conformal dilations ``e - (e . p) p`` change the energy
    not at all or only a little; stepping along them would make the result drift
    with rounding, so the steps stay orthogonal to them.
    """
    # Least squares by the 6 x 6 normal equations, in closed form for unit vectors p: the
    # fields' products are (p x e_j).(p x e_k) = (e_j - p_j p).(e_k - p_k p) = delta_jk - p_j p_k
    # and (p x e_j).(e_k - p_k p) = eps_jkl p_l; their products with X are X x p and X's tangent
    # part. No (3n, 6) matrix is built.
    kernels = _kernels.available_points(len(P))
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


#: Times per step the corners of triangles that would flip are held still before the step is halved.
FREEZE_ROUNDS = 3
#: Steps in a row with a small gain, each cut short by a triangle about to flip, that end a run.
STALL_STEPS = 3
#: Steps over which a plain retry's pace is measured against the quasi-Newton run it races.
RACE_GRACE = 5
#: Budgets up to which a ``"bb1"`` run that stops early is raced by a ``"bb2"`` one (see refine_angles).
BB1_RETRY_MAX = 50
#: Pairs kept by the L-BFGS update of the preconditioned steps.
LBFGS_MEMORY = 6
#: A plain step's first trial is this times the step before it.
PLAIN_GROWTH = 2.0
#: Quasi-Newton steps in a row taken at under ``TINY_STEP`` of their length after which a ``"bb1"``
#: run goes on with ``"bb2"``: its scale is then off by as much, where otherwise a tiny step is an
#: isolated event from which bb1 recovers.
TINY_STEP = 1e-6
TINY_RUN = 5
#: Relative energy gain per plain step below which the descent switches to L-BFGS (or after
#: ``max_plain`` plain steps, where :func:`refine_angles` is given one: the fast preset's).
QN_SWITCH = 1e-2
#: Share of a quasi-Newton run's steps cut short by a triangle about to flip above which
#: plain preconditioned steps are raced against it.
WALLED_SHARE = 0.5


def _lbfgs_direction(G: np.ndarray, W: np.ndarray, history: list, lu, scaling: str = "bb2") -> np.ndarray:
    """``H G`` for the L-BFGS inverse Hessian built on ``lu`` (the preconditioner ``K``) as its start.

    ``W`` is ``K^-1 G`` and each pair ``(s, y, 1 / y.s, K^-1 y)`` carries its own solve, so by
    linearity the start's ``K^-1 q`` needs no solve here: one solve a step in all (the bb2
    scaling would otherwise need a second, of ``y``). The start is ``gamma K^-1`` with ``gamma`` from the newest pair:
    ``"bb2"`` ``s.y / y.K^-1 y``, ``"bb1"`` ``s.K s / s.y`` (``lu.matrix`` is ``K``).
    """
    # (each pair's dot product and updates in one compiled pass where the kernels are at hand, in
    # place of some 30 calls of numpy)
    kernels = _kernels.available_points(len(G)) if all(_c_arrays(h[:2] + h[3:]) for h in history) else None
    q, u = G.copy(), W.copy()
    alphas = []
    for s, y, rho, Z in reversed(history):
        if kernels is not None:
            a = kernels.pair_back(s, y, Z, rho, q, u)
        else:
            a = rho * _dot(s, q)
            _axpy(-a, y, q)
            _axpy(-a, Z, u)  # (u = K^-1 q throughout)
        alphas.append(a)
    if history:
        # Scale the start like the newest pair's curvature (s.y / y.K^-1 y, Nocedal and Wright 7.20
        # with K as the metric): unscaled, the steps overshot 4-8 times on armadillo.
        # "bb1" (s.K s / s.y, the longer of Barzilai and Borwein's two): on the mean error's long
        # runs it goes on where "bb2" stalls.
        s, y, rho, Z = history[-1]
        if scaling == "bb1":
            r = u * (lu.quadratic(s) * rho)
        else:
            r = u * (1.0 / (rho * _dot(y, Z)))
    else:
        r = u
    for (s, y, rho, _), a in zip(history, reversed(alphas), strict=True):
        if kernels is not None:
            kernels.pair_forward(y, s, rho, a, r)
        else:
            _axpy(a - rho * _dot(y, r), s, r)
    return r


def _c_arrays(arrays) -> bool:
    """Are these all C-contiguous, aligned, writeable float arrays (as the compiled kernels take them)?"""
    return all(a is not None and a.dtype == np.float64 and a.flags.carray for a in arrays)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """``sum(a * b)`` of (n, 3) arrays without the temporary product.

    Not BLAS's ``ddot``: OpenBLAS threads it from 10k entries, and its threads then wait on
    CHOLMOD's (another OpenBLAS, cvxopt's), still spinning after a solve.
    """
    return float(np.einsum("ij,ij->", a, b))


def _axpy(a: float, x: np.ndarray, y: np.ndarray) -> None:
    """``y += a x`` in place, without the temporary ``a x`` where the kernels are at hand."""
    kernels = _kernels.available_points(len(y))
    if kernels is not None and y.flags.c_contiguous:
        kernels.axpy(a, np.ascontiguousarray(x, dtype=float), y)
    else:
        y += a * x


def refine_angles(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    iterations: int = 40,
    tau: float = TAU,
    rtol: float = REFINE_RTOL,
    refactor_every: int = REFACTOR_EVERY,
    loss: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    area_weight: float = 0.0,
    theta0: np.ndarray | None = None,
    cot: np.ndarray | None = None,
    scaling: str = "bb2",
    space: SphereSpace = SPHERE,
    preconditioner: PreconditionerSlot | None = None,
    max_plain: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[np.ndarray, RefineInfo]:
    """Lower the corner-angle error of a bijective map to the sphere, keeping it bijective.

    Parameters
    ----------
    V : (n, 3) float array, the input surface
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array of unit vectors with no flipped triangle
    iterations : int
        Most preconditioned descent steps.
    tau : float
        See :func:`angle_energy`.
    rtol : float
        Stop when a step lowers the energy by less than this fraction.
    refactor_every : int
        Steps between refactorisations of the preconditioner.
    loss : callable, optional
        Per-corner loss of the angle error, see :func:`angle_energy`.
    area_weight : float
        Adds :func:`log_area_energy` with this weight (0: angles only), trading a little
        angle error for less area distortion.
    theta0, cot : (m, 3) float arrays, optional
        The input's corner angles and their cotangents, when already at hand (several passes).
    scaling : {"bb2", "bb1"}
        How the quasi-Newton start is scaled (see ``_lbfgs_direction``); the mean-error
        refinement uses ``"bb1"``.
    space : SphereSpace, optional
        Where the points move (default the unit sphere; :mod:`conformap.maps.disk` gives the plane's).
    preconditioner : PreconditionerSlot, optional
        Where the preconditioner is kept for the next pass over the same mesh (the map's passes share one).
    max_plain : int, optional
        Plain preconditioned steps before the L-BFGS ones at most (default: until one gains less
        than :data:`QN_SWITCH`; see :data:`conformap.maps.options.QUALITY_MAX_PLAIN`).
    progress : callable, optional
        Called after each step with the steps taken so far (every run's: a rerun or a race
        below counts on), e.g. to show that a long pass moves.

    Returns
    -------
    S2 : (n, 3) float array of unit vectors, no flipped triangle
    info : RefineInfo

    Raises
    ------
    ValueError
        If ``S`` has flipped triangles (repair them first with :func:`repair_flips`).

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery, sphere_map
    >>> from conformap.mesh.distortion import angle_distortion
    >>> V, F = gallery.bumpy_sphere(2)
    >>> m = sphere_map(V, F, method="paper")
    >>> S2, info = refine_angles(m.V, m.F, m.S)
    >>> bool(angle_distortion(V, S2, F).mean() < 0.5 * angle_distortion(V, m.S, F).mean())
    True
    >>> info.energy_end < info.energy_start
    True
    """
    t0 = time.perf_counter()
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    P0 = np.array(S, dtype=float)
    theta0 = corner_angles(V, F) if theta0 is None else theta0
    cot = cotangents(V, F) if cot is None else cot
    energy = _objective(V, F, theta0, tau, loss, area_weight)
    start = energy(P0, gradient=True)  # (every run below starts from it: evaluated once)
    flipped = flipped_faces(P0, F).size
    if flipped:
        raise ValueError(f"refine_angles needs a map without flipped triangles; {flipped} are flipped")
    # (one preconditioner for every run below, and for the caller's next pass when it gives a slot)
    slot = PreconditionerSlot() if preconditioner is None else preconditioner
    common = {"space": space, "slot": slot, "start": start, "max_plain": max_plain, "on_step": None}
    if progress is not None:
        taken = itertools.count(1)
        common["on_step"] = lambda: progress(next(taken))
    P, E0, E, it, stopped, walled, trace = _descend(
        P0, F, energy, cot, iterations, rtol, refactor_every, quasi_newton=True, scaling=scaling, **common
    )
    if scaling == "bb1" and stopped == "converged" and it < iterations <= BB1_RETRY_MAX:
        # bb1's long steps can stall against slivers about to flip: a short run that stops early
        # is run again with bb2 from the start, the better kept (long runs, best's, are not).
        P2, _, E2, it2, stopped2, walled2, trace2 = _descend(
            P0, F, energy, cot, iterations, rtol, refactor_every, quasi_newton=True, scaling="bb2", **common
        )
        if E2 < E:  # (the race below looks at the run kept, not at the last one run)
            P, E, stopped, walled, trace = P2, E2, stopped2, walled2, trace2
        it += it2
    if stopped != "iterations" and walled > WALLED_SHARE and it < iterations:
        # Most quasi-Newton steps were cut short by triangles about to flip (input slivers,
        # whose angles barely change as they degenerate): such runs can stall against
        # that wall, so race plain preconditioned steps against it from the start, given up
        # once they fall behind, and keep the better. Both runs share the step budget.
        P2, _, E2, it2, stopped2, _, _ = _descend(
            P0, F, energy, cot, iterations - it, rtol, refactor_every, quasi_newton=False, rival=trace, **common
        )
        if E2 < E:
            P, E, it, stopped = P2, E2, it + it2, stopped2
    return P, RefineInfo(it, E0, E, stopped, time.perf_counter() - t0)


def polish_worst(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    threshold: float = POLISH_DEGREES,
    rings: int = POLISH_RINGS,
    iterations: int = POLISH_STEPS,
    theta0: np.ndarray | None = None,
    cot: np.ndarray | None = None,
    space: SphereSpace = SPHERE,
) -> tuple[np.ndarray, PolishInfo]:
    """Refine the patch around the worst corners alone, everything outside it held.

    A whole-mesh refinement is slow to reach isolated hot spots (triangles squashed where the
    map crowds them, whose neighbours are near flipping and cut every step short), and its
    steps cost a solve over the whole mesh. Here the faces whose worst corner is off by more
    than ``threshold`` degrees, and ``rings`` edge rings around them, are refined on their own
    (:func:`refine_angles` on that patch, its border held, the preconditioner the patch's
    Dirichlet problem), and the result is kept only where the patch's worst corner goes down
    and the whole map's mean angle error rises by at most :data:`POLISH_MEAN_SLACK` of itself.

    Parameters
    ----------
    V : (n, 3) float array, the input surface
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array, a map with no flipped triangle
    threshold : float
        Degrees of corner error above which a face is polished.
    rings : int
        Edge rings of free vertices around those faces.
    iterations : int
        Most refinement steps on the patch.
    theta0, cot : (m, 3) float arrays, optional
        The input's corner angles and their cotangents, when at hand.
    space : SphereSpace, optional
        Where the points move (default the unit sphere): a space whose steps treat each point
        alone, since the patch is refined in its own numbering (not the disk map's
        :class:`~conformap.maps.disk.PlaneSpace`, which names its boundary by the whole mesh's numbers).

    Returns
    -------
    S2 : (n, 3) float array
        ``S`` with the patch's vertices moved (``S`` itself, not a copy, where nothing was kept).
    info : PolishInfo

    Examples
    --------
    A map of a bumpy sphere with one vertex dragged across a neighbour's triangles: its
    corners there are off by far more than 40 degrees until the patch around them is polished.

    >>> import numpy as np
    >>> from conformap import gallery, sphere_map
    >>> from conformap.mesh.distortion import angle_distortion, flipped_faces
    >>> V, F = gallery.bumpy_sphere(2)
    >>> S = sphere_map(V, F).S
    >>> S[0] = S[0] + 0.8 * (S[F[F[:, 0] == 0][0, 1]] - S[0])
    >>> S[0] /= np.linalg.norm(S[0])
    >>> bool(flipped_faces(S, F).size == 0), bool(angle_distortion(V, S, F).max() > 40)
    (True, True)
    >>> S2, info = polish_worst(V, F, S)
    >>> bool(info.kept), bool(angle_distortion(V, S2, F).max() < 0.5 * info.max_before)
    (True, True)
    """
    t0 = time.perf_counter()
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    theta0 = corner_angles(V, F) if theta0 is None else theta0
    corner_err = np.abs(corner_angles(S, F) - theta0)
    err = corner_err.max(axis=1)
    worst = float(np.degrees(err.max())) if len(err) else 0.0
    bad = err > np.radians(threshold)
    free = np.zeros(len(S), dtype=bool)
    free[F[bad].ravel()] = True
    for _ in range(rings):
        free[F[faces_touching(free, F)].ravel()] = True

    def unchanged(vertices=0, iterations=0):
        return S, PolishInfo(int(bad.sum()), vertices, worst, worst, iterations, False, time.perf_counter() - t0)

    if not bad.any() or free.sum() > POLISH_MAX_SHARE * len(S):
        return unchanged()
    faces = np.flatnonzero(faces_touching(free, F))  # (the faces that can change)
    verts, local = np.unique(F[faces], return_inverse=True)
    Fp, held = local.reshape(-1, 3), ~free[verts]
    cot = cotangents(V, F) if cot is None else cot
    slot = PreconditionerSlot(held=held)
    P, info = refine_angles(
        V[verts],
        Fp,
        S[verts],
        iterations=iterations,
        theta0=theta0[faces],
        cot=cot[faces],
        space=PatchSpace(held, space),
        preconditioner=slot,
    )
    after = np.abs(corner_angles(P, Fp) - theta0[faces])
    before = corner_err[faces]
    moved = int((~held).sum())
    if not (after.max() < before.max() and after.sum() - before.sum() <= POLISH_MEAN_SLACK * corner_err.sum()):
        return unchanged(moved, info.iterations)
    T = S.copy()
    T[verts[~held]] = P[~held]
    rest = np.delete(err, faces)
    best = float(np.degrees(max(after.max(), rest.max() if rest.size else 0.0)))
    return T, PolishInfo(int(bad.sum()), moved, worst, best, info.iterations, True, time.perf_counter() - t0)


def _objective(V, F, theta0, tau, loss, area_weight):
    """The energy :func:`refine_angles` descends: :func:`angle_energy`, plus :func:`log_area_energy` if weighted."""
    angles = functools.partial(angle_energy, F=F, theta0=theta0, tau=tau, loss=loss)
    if not area_weight:
        return angles
    share = face_areas(V, F)
    share = share / share.sum()

    def energy(P, gradient=False):
        E, G, det, area2 = angles(P, gradient=gradient)
        Ea, Ga = log_area_energy(P, F, share, area_weight, gradient=gradient)
        return E + Ea, (G + Ga if gradient else None), det, area2

    return energy


def _descend(
    P,
    F,
    energy,
    cot,
    iterations,
    rtol,
    refactor_every,
    *,
    quasi_newton,
    rival=None,
    scaling="bb2",
    space=SPHERE,
    slot,
    start=None,
    max_plain=None,
    on_step=None,
):
    """The descent loop of :func:`refine_angles`: L-BFGS on the preconditioner, or plain preconditioned steps.

    Returns the points, the start and end energies, the steps taken, why it stopped,
    the share of steps whose first trial would have flipped a triangle and the energy
    after each step. With ``rival`` (another run's energies per step) the run stops
    (``"behind"``) once, at its pace over the last ``RACE_GRACE`` steps, it would not get
    below the rival's final energy within the budget. ``start``: ``energy(P, gradient=True)``, where
    the caller has it. ``max_plain``: see :func:`refine_angles`. ``on_step``: called after each step.
    A ``"bb1"`` run whose quasi-Newton steps are taken at under :data:`TINY_STEP` of their length
    :data:`TINY_RUN` times in a row goes on with ``"bb2"``.
    """
    E, G, _, area2 = energy(P, gradient=True) if start is None else start
    E0, step, stopped, it, walled = E, 1.0, "iterations", 0, 0
    lu = None
    history: list[tuple[np.ndarray, ...]] = []  # L-BFGS pairs (s, y, 1 / y.s, K^-1 y)
    qn_on = False  # plain preconditioned steps first: they take the large early corrections best
    G = space.tangent(G, P)
    W = W_last = None  # K^-1 G, the step's one solve; K^-1 G of the step before
    trace: list[float] = []
    stall = tiny = 0  # (tiny: quasi-Newton steps in a row taken at under TINY_STEP)
    for it in range(1, iterations + 1):
        refactor = lu is None or (it - 1) % refactor_every == 0
        lu, W = _step_solve(lu, refactor, G, W, W_last, history, (F, cot, area2, slot))
        d = space.gauge_free(space.tangent(-_lbfgs_direction(G, W, history if qn_on else [], lu, scaling), P), P)
        slope = _dot(G, d)
        if slope >= 0 and qn_on:  # not a descent direction: restart from the preconditioned gradient
            history.clear()
            d = space.gauge_free(space.tangent(-W, P), P)
            slope = _dot(G, d)
        if slope >= 0:
            stopped = "converged"
            break
        step = 1.0 if qn_on and history else min(1.0, PLAIN_GROWTH * step)
        cubic = _orientation_cubic(P, d, F)
        found, blocked = _line_search(P, d, slope, step, E, F, energy, cubic, space=space)
        walled += blocked
        if blocked:
            found = _try_frozen(P, d, G, slope, step, E, F, energy, cubic, found, space)
        if found is None:
            if qn_on:  # the quasi-Newton direction led nowhere: go on with plain preconditioned steps
                qn_on = quasi_newton = False
                history.clear()
                continue
            stopped = "line search"
            it -= 1
            break
        Q, E2, step, G2, a2 = found
        tiny = tiny + 1 if qn_on and history and step < TINY_STEP else 0
        scaling = "bb2" if tiny >= TINY_RUN else scaling
        if G2 is None:  # (a later trial, evaluated without its gradient)
            E2, G2, _, a2 = energy(Q, gradient=True)
        G2 = space.tangent(G2, Q)
        if quasi_newton:  # (switched off for good after a stall; its K^-1 y comes with the next solve)
            _remember(history, P, Q, G, G2, space)
        P, G, W, W_last, area2 = Q, G2, None, W, a2
        gain = (E - E2) / E if E > 0 else 0.0
        E = E2
        trace.append(E)
        if on_step is not None:
            on_step()
        if rival and it > RACE_GRACE and E > rival[-1]:
            # Given up when, at its recent pace, it would not reach the rival's end within the budget.
            pace = (trace[-1 - RACE_GRACE] - E) / RACE_GRACE
            if pace <= 0 or (E - rival[-1]) / pace > iterations - it:
                stopped = "behind"
                break
        stall = stall + 1 if gain < rtol else 0
        if gain < rtol and (not blocked or stall >= STALL_STEPS):
            # (a small gain from a step cut short by a triangle about to flip is no sign of
            # convergence: the next direction may well go round it)
            if qn_on:  # a stalled quasi-Newton run: go on with plain preconditioned steps for good
                qn_on = quasi_newton = False
                history.clear()
                stall = 0
                continue
            stopped = "converged"
            break
        if quasi_newton and not qn_on and (gain < QN_SWITCH or (max_plain is not None and it >= max_plain)):
            qn_on = True  # plain steps have reached their slow, linear phase (or their count): L-BFGS
    return P, E0, E, it, stopped, walled / max(it, 1), trace


def _try_frozen(P, d, G, slope, step, E, F, energy, cubic, found, space=SPHERE):
    """A step blocked by near-degenerate triangles, tried again with their corners held still.

    Near-degenerate triangles can cut every step short; the full step is also tried with the
    corners of the blocking triangles held still (up to :data:`FREEZE_ROUNDS` times, as more
    triangles block), and whichever of ``found`` and this is lower is returned.
    """
    d2, slope2, c = d, slope, cubic.copy()
    for _ in range(FREEZE_ROUNDS):
        hit = ~_keeps_orientation(c, step)
        if not hit.any():
            break
        held = np.zeros(len(P), dtype=bool)
        held[F[hit].ravel()] = True
        d2 = d2.copy()
        d2[held] = 0.0
        slope2 = _dot(G, d2)
        near = np.flatnonzero(faces_touching(held, F))  # only these faces' cubics change
        c[:, near] = _orientation_cubic(P, d2, F[near])
    if slope2 < 0 and d2 is not d:
        other, _ = _line_search(P, d2, slope2, step, E, F, energy, c, halvings=2, space=space)
        if other is not None and (found is None or other[1] < found[1]):
            return other
    return found


def _step_solve(lu, refactor: bool, G: np.ndarray, W, W_last, history: list, refactor_with: tuple):
    """The preconditioner ``K`` and ``W = K^-1 G`` for a step: ``K`` refactorised where ``refactor``
    (from ``refactor_with``, ``(F, cot, area2, slot)``; every pair gets its ``K^-1 y`` anew), else
    ``W`` solved where it is None, the newest pair's ``K^-1 y = W - W_last`` with it.

    Solved when a step needs it, not as the step before ends: a run's last step needs none (one
    solve fewer a pass), nor does a step after which the run stops.
    """
    if refactor:
        F, cot, area2, slot = refactor_with
        lu = _preconditioner(F, cot, area2, len(G), slot)
        W = lu.solve(G)
        _resolve_pairs(history, lu)
    elif W is None:
        W = lu.solve(G)
        if history and history[-1][3] is None:
            s, y, rho, _ = history[-1]
            history[-1] = (s, y, rho, W - W_last)
    return lu, W


def _resolve_pairs(history: list, lu) -> None:
    """Give the L-BFGS pairs their ``K^-1 y`` anew, for a refactorised preconditioner ``lu`` (one solve)."""
    if history:
        Zs = np.split(lu.solve(np.concatenate([h[1] for h in history], axis=1)), len(history), axis=1)
        # (each its own C-contiguous copy, as the compiled two-loop takes them, not a column slice)
        history[:] = [(s, y, rho, np.ascontiguousarray(Z)) for (s, y, rho, _), Z in zip(history, Zs, strict=True)]


def _remember(history: list, P, Q, G, G2, space=SPHERE) -> None:
    """Add the L-BFGS pair of the step ``P -> Q`` (gradients ``G``, ``G2``) if its curvature is positive.

    ``y = G2 - G`` without moving ``G`` to ``Q``'s tangent plane, so that ``K^-1 y`` is the
    difference of the two steps' solves (:func:`_step_solve` fills it in with the next one); ``s``
    lies in that plane, so ``s.y`` is the same either way.
    """
    sk, yk = space.tangent(Q - P, Q), G2 - G
    ys = _dot(yk, sk)
    if ys > CURVATURE_RTOL * float(np.sqrt(_dot(yk, yk) * _dot(sk, sk))):  # curvature condition
        history.append((sk, yk, 1.0 / ys, None))  # (K^-1 y: None until the next solve)
        del history[:-LBFGS_MEMORY]


def _line_search(P, d, slope, step, E, F, energy, cubic, halvings=40, space=SPHERE):
    """Backtrack from ``step`` along ``d`` to a point that lowers the energy enough and flips nothing.

    Returns ``((Q, E2, step, G2, area2) or None, blocked)``, ``blocked`` when the first trial would
    have flipped a triangle. ``cubic`` is :func:`_orientation_cubic` of ``P`` and ``d``. The first
    trial is evaluated with its gradient (``G2``, ``area2``; None after a later trial): it is
    taken most of the time, and the gradient costs a sixth of an evaluation where a second
    evaluation would cost a whole one. With the compiled kernels every trial is (the gradient
    costs little more than the energy there): a later trial taken needs no second evaluation.
    """
    blocked = None
    every = _kernels.available(len(F)) is not None
    first = True
    for _ in range(halvings):
        if not _all_keep_orientation(cubic, step):
            blocked = True if blocked is None else blocked
        else:
            Q = space.retract(P, step, d)
            E2, G2, det2, area2 = energy(Q, gradient=first or every)
            first = False
            feasible = bool(np.all(det2 > 0))  # the cubic's sign, checked once more after rounding
            blocked = (not feasible) if blocked is None else blocked
            if feasible and E2 <= E + ARMIJO * step * slope:
                return (Q, E2, step, G2, area2), blocked
        step *= 0.5
        if step < MIN_STEP:
            break
    return None, bool(blocked)


def repair_flips(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    max_rings: int = 64,
    weight_floor: float = WEIGHT_FLOOR,
) -> tuple[np.ndarray, RepairInfo]:
    """Untangle flipped triangles by re-solving a growing patch around them.

    Each connected patch (the vertices within ``k`` edge rings of flipped triangles,
    for ``k`` = 1, 2, 4, ... until fewer triangles are flipped) is rotated so its centre
    sits at the south pole, where the stereographic chart keeps full precision, and
    its vertices are replaced by the harmonic interpolation of the fixed patch border
    with cotangent weights clamped to ``weight_floor``. Positive weights cannot fold a
    disk with a convex border (Tutte, Floater); rounds repeat around whatever flips
    remain, and the result says how many are left.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array of unit vectors
    max_rings : int
        Largest patch tried.
    weight_floor : float
        Smallest cotangent weight in the patch.

    Returns
    -------
    S2 : (n, 3) float array of unit vectors
    info : RepairInfo
    """
    t0 = time.perf_counter()
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    S = np.array(S, dtype=float)
    flipped = flipped_faces(S, F)
    before = int(flipped.size)
    if before == 0:
        return S, RepairInfo(0, 0, 0, 0, time.perf_counter() - t0)
    # Everything below works on the faces around the patches only, never the whole mesh's
    # clamped Laplacian.
    best, best_count, rings, patch_size = S, before, 0, 0
    for _ in range(16):  # rounds: each re-solves patches around the flips still left
        improved = False
        k = 1
        while k <= max_rings:
            trial, size, faces = _resolve_patches(V, S if not improved else best, F, flipped, k, weight_floor)
            if trial is None:
                break
            left = faces[flipped_faces(trial, F[faces])]  # (only the patches' faces moved; every flip is one)
            rings, patch_size = k, size
            if left.size < best_count:
                best, best_count, improved, best_left = trial, int(left.size), True, left
                break
            k *= 2
        if not improved or best_count == 0:
            break
        S, flipped = best, best_left
    return best, RepairInfo(before, best_count, rings, patch_size, time.perf_counter() - t0)


def _resolve_patches(V, S, F, flipped, k, weight_floor):
    """Re-solve every connected patch of the ``k``-ring around ``flipped`` in its own chart.

    Returns the new points, the number of vertices re-solved and the faces that touch them
    (sorted), or ``(None, 0, None)`` when the patches would cover almost the whole mesh.
    """
    n = len(S)
    mask = np.zeros(n, dtype=bool)
    mask[F[flipped].ravel()] = True
    for _ in range(k):
        mask[F[faces_touching(mask, F)].ravel()] = True
    if mask.sum() > n - 3:
        return None, 0, None
    faces = np.flatnonzero(faces_touching(mask, F))
    verts, local = np.unique(F[faces], return_inverse=True)
    # Clamped both ways: no negative weight (those can fold) and no huge one (slivers would dominate).
    w = np.clip(cotangents(V, F[faces]), weight_floor, WEIGHT_CAP) / 2.0
    L = edge_weight_laplacian(local.reshape(-1, 3), w, len(verts))  # (every edge at a patch vertex, whole)
    inner = np.flatnonzero(mask[verts])
    sub = L[inner][:, inner].tocoo()
    label = component_labels(sub.row, sub.col, len(inner), _kernels.available_points(len(inner)))
    trial = S.copy()
    for c in range(label.max() + 1):
        part = inner[label == c]
        row = L[part]
        border = np.setdiff1d(row.indices, inner)  # (its fixed neighbours)
        # A chart centred on the patch: the stereographic plane keeps full precision there.
        centre = S[verts[part]].sum(axis=0)
        R = rotation_to_south(centre / np.linalg.norm(centre))
        w_border = sphere_to_plane(S[verts[border]] @ R.T)
        rhs = -(row[:, border] @ w_border)
        x = SPDFactor(row[:, part], "a flip repair's patch").solve(np.stack([rhs.real, rhs.imag], axis=1))
        u = inverse_stereographic(x[:, 0] + 1j * x[:, 1]) @ R
        trial[verts[part]] = u / np.linalg.norm(u, axis=1, keepdims=True)
    return trial, int(inner.size), faces
