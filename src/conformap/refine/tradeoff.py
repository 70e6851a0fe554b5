"""Trade angle for area: Gauss-Newton on a bijective sphere map's corner-angle and log-area errors.

The residuals are every corner's angle error (radians) and every triangle's log area ratio, its
share of ``sum det`` over its share of the surface's area, centred (the total is free). ``det``
is the chord tetrahedron's with the centre: positive for every unflipped triangle, so each
step's line search refuses a fold, and its log changes by ``O(1)`` per step however crowded
the start (a conformal map's smallest triangles hold 1e-12 of the sphere). Each step solves
the damped normal equations ``(J^T J + lambda D) u = -J^T r`` in the points' tangent planes
with the sparse Cholesky of :mod:`conformap.linalg.factor`, the free total by Sherman-Morrison.

``balance`` in [0, 1] sets the log-area rows' weight against the angle rows' on a log scale
from :data:`RATIO_LOW` to :data:`RATIO_HIGH` (0: no change). The angle rows are never dropped:
they keep the triangles' shapes, without which an area-preserving map grows slivers whose
planes near the centre, where ``det`` and the chord area part.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from conformap._numeric import cross_rows, dot_rows
from conformap.backend import Backend, resolve_backend
from conformap.linalg.factor import SPDFactor, lower_triangle
from conformap.mesh.distortion import corner_angles, flipped_faces
from conformap.mesh.geometry import face_areas
from conformap.refine.energies import _corner_terms

__all__ = ["TradeInfo", "trade_angle_for_area", "RATIO_LOW", "RATIO_HIGH"]

#: The log-area rows' weight over the angle rows' (per row, radians against log units) at a
#: balance just above 0 and at 1; between them it grows geometrically.
RATIO_LOW = 1e-3
RATIO_HIGH = 30.0
#: Levenberg-Marquardt damping, a share of the normal matrix's diagonal.
DAMPING = 1e-4
#: A step that lowers the objective by less than this fraction ends the descent.
TRADE_RTOL = 1e-4
#: Halvings of a step before the descent gives up.
HALVINGS = 30


@dataclass(frozen=True)
class TradeInfo:
    """What :func:`trade_angle_for_area` did: steps, the objective before and after, why it
    stopped (``"converged"``, ``"iterations"``, ``"blocked"`` or ``"balance 0"``) and seconds."""

    iterations: int
    objective_start: float
    objective_end: float
    stopped: str
    seconds: float


def area_ratio(balance: float) -> float:
    """The log-area rows' weight over the angle rows' for ``balance`` (0 for 0)."""
    if not 0.0 <= balance <= 1.0:
        raise ValueError(f"balance must be from 0 to 1, got {balance!r}")
    return 0.0 if balance == 0 else float(RATIO_LOW ** (1.0 - balance) * RATIO_HIGH**balance)


@dataclass
class _State:
    """The points and what the residuals and their Jacobian need of them."""

    P: np.ndarray
    p: list
    det: np.ndarray
    normal: np.ndarray
    edges: list
    angle: np.ndarray  # (m, 3) angle errors
    area: np.ndarray  # (m,) centred log area ratios


def _state(P: np.ndarray, F: np.ndarray, theta0: np.ndarray, log_share: np.ndarray) -> _State | None:
    """The residuals at ``P``, or None where a triangle is flipped (``det <= 0``)."""
    p, normal, c2, det = _corner_terms(P, F)
    if not np.all(det > 0):
        return None
    edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]]  # edge k from corner k to k + 1
    theta = np.stack([np.arctan2(c2, -dot_rows(edges[k], edges[(k + 2) % 3])) for k in range(3)], axis=1)
    la = np.log(det) - log_share
    return _State(P, p, det, normal, edges, theta - theta0, la - la.mean())


def _objective(s: _State, wa: float, wl: float) -> float:
    return wa * float(np.sum(s.angle**2)) + wl * float(np.sum(s.area**2))


def _tangent_basis(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two orthonormal tangent vectors at each point."""
    helper = np.where(np.abs(P[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = cross_rows(P, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, cross_rows(P, e1)


def _jacobian_values(s: _State, F: np.ndarray, wa: float, wl: float, basis) -> tuple[list, list, list]:
    """The weighted residuals' Jacobian in the tangent coordinates as rows, columns and values:
    ``3m`` angle rows (none where ``wa`` is 0), then ``m`` area rows."""
    m = len(F)
    e1, e2 = basis
    rows, cols, vals = [], [], []

    def add(r, k, g):  # d(rows r)/d(corner k's point) = g, (m, 3)
        v = F[:, k]
        rows.extend([r, r])
        cols.extend([2 * v, 2 * v + 1])
        vals.extend([dot_rows(g, e1[v]), dot_rows(g, e2[v])])

    face = np.arange(m)
    if wa > 0:
        w = np.sqrt(wa)
        # d(angle at k)/d p_k+1 = -(n x e_k)/|e_k|^2, d/d p_k+2 = -(n x e_k+2)/|e_k+2|^2, p_k the opposite sum
        g = [cross_rows(s.normal, e) / dot_rows(e, e)[:, None] for e in s.edges]
        for k in range(3):
            after, before = g[k], g[(k + 2) % 3]
            add(3 * face + k, k, w * (after + before))
            add(3 * face + k, (k + 1) % 3, -w * after)
            add(3 * face + k, (k + 2) % 3, -w * before)
    w = np.sqrt(wl)
    p = s.p
    for k, d in enumerate((cross_rows(p[1], p[2]), cross_rows(p[2], p[0]), cross_rows(p[0], p[1]))):
        add(3 * m + face, k, (w / s.det)[:, None] * d)  # d log det / d p_k
    return rows, cols, vals


class _NormalEquations:
    """The Gauss-Newton steps of one descent: the Jacobian's pattern is the mesh's, so it is laid
    out once (each step only writes its values), and the sparse Cholesky's analysis of ``J^T J``
    is kept for every later step (CHOLMOD refactorises the numbers alone)."""

    def __init__(self, F: np.ndarray, n: int, wa: float, wl: float, cholesky: str):
        self.F, self.n, self.wa, self.wl, self.cholesky = F, n, wa, wl, cholesky
        self.order = self.J = self.factor = None

    def _matrix(self, s: _State, basis) -> sp.csr_matrix:
        rows, cols, vals = _jacobian_values(s, self.F, self.wa, self.wl, basis)
        data = np.concatenate(vals)
        if self.J is None:  # (the CSR layout of the pattern, and where each value goes in it)
            slots = np.arange(len(data), dtype=float)
            shape = (4 * len(self.F), 2 * self.n)
            self.J = sp.csr_matrix((slots, (np.concatenate(rows), np.concatenate(cols))), shape=shape)
            self.order = self.J.data.astype(np.int64)
        self.J.data = data[self.order]
        return self.J

    def step(self, s: _State) -> np.ndarray:
        """The Gauss-Newton step at ``s``, (n, 3) tangent vectors."""
        m = len(self.F)
        basis = _tangent_basis(s.P)
        J = self._matrix(s, basis)
        r = np.concatenate([np.sqrt(self.wa) * s.angle.ravel(), np.sqrt(self.wl) * s.area])
        H = (J.T @ J).tocsc()
        d = H.diagonal()
        L = lower_triangle(H + sp.diags(DAMPING * d + 1e-12 * d.mean()))
        if self.factor is None:
            self.factor = SPDFactor.from_lower(L, "the trade-off's normal equations", self.cholesky)
        else:
            self.factor.refactor_lower(L)
        g = J.T @ r
        # the area rows are centred: their mean direction u is taken out (H - u u^T, Sherman-Morrison)
        u = np.asarray(J[3 * m :].sum(axis=0)).ravel() / np.sqrt(m)
        Hg, Hu = self.factor.solve(g), self.factor.solve(u)
        x = -(Hg + Hu * (u @ Hg) / (1.0 - u @ Hu))
        return x[0::2, None] * basis[0] + x[1::2, None] * basis[1]


def trade_angle_for_area(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    balance: float,
    *,
    iterations: int = 60,
    backend: Backend | None = None,
) -> tuple[np.ndarray, TradeInfo]:
    """Move a bijective sphere map towards equal areas, ``balance`` from 0 (as it is) to 1.

    Parameters
    ----------
    V : (n, 3) float array, the surface
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array of unit vectors, no flipped triangle
    balance : float in [0, 1]
    iterations : int
        Gauss-Newton steps at most.
    backend : Backend, optional
        Whose sparse Cholesky the steps use (default the environment's).

    Returns
    -------
    S2 : (n, 3) float array of unit vectors, no flipped triangle (``S`` itself for balance 0)
    info : TradeInfo

    Raises
    ------
    ValueError
        For a balance outside [0, 1] or a map with flipped triangles.

    Examples
    --------
    >>> from conformap import gallery, sphere_map
    >>> from conformap.mesh.distortion import distortion_summary
    >>> V, F = gallery.bumpy_sphere(2)
    >>> m = sphere_map(V, F)
    >>> S2, info = trade_angle_for_area(V, m.F, m.S, 1.0)
    >>> a, b = distortion_summary(V, m.S, m.F), distortion_summary(V, S2, m.F)
    >>> b["flipped"], b["log_area_mean_abs"] < 0.1 * a["log_area_mean_abs"]
    (0, True)
    """
    t0 = time.perf_counter()
    ratio = area_ratio(balance)
    V, F, P = np.asarray(V, dtype=float), np.asarray(F), np.array(S, dtype=float)
    if flipped_faces(P, F).size:
        raise ValueError(f"trade_angle_for_area needs a map without flipped triangles; {flipped_faces(P, F).size} are")
    if ratio == 0:
        return P, TradeInfo(0, 0.0, 0.0, "balance 0", time.perf_counter() - t0)
    m = len(F)
    wa, wl = 1.0 / (3 * m), ratio / m
    share = face_areas(V, F)
    log_share, theta0 = np.log(share / share.sum()), corner_angles(V, F)
    s = _state(P, F, theta0, log_share)
    E0 = E = _objective(s, wa, wl)
    normal = _NormalEquations(F, len(P), wa, wl, (resolve_backend() if backend is None else backend).cholesky)
    stopped, it = "iterations", 0
    for it in range(1, iterations + 1):
        D, t, found = normal.step(s), 1.0, None
        for _ in range(HALVINGS):
            Q = s.P + t * D
            Q /= np.linalg.norm(Q, axis=1, keepdims=True)
            q = _state(Q, F, theta0, log_share)
            E2 = np.inf if q is None else _objective(q, wa, wl)
            if E2 < E:
                found = q
                break
            t *= 0.5
        if found is None:
            stopped, it = "blocked", it - 1
            break
        s, gain, E = found, (E - E2) / E, E2
        if gain < TRADE_RTOL:
            stopped = "converged"
            break
    return s.P, TradeInfo(it, E0, E, stopped, time.perf_counter() - t0)
