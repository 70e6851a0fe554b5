"""Trade angle for area: Gauss-Newton on a bijective sphere map's corner-angle and log-area errors.

The residuals are every corner's angle error (radians) and every triangle's log area ratio, its
share of ``sum det`` over its share of the surface's area, centred (the total is free). ``det``
is the chord tetrahedron's with the centre: positive for every unflipped triangle, so each
step's line search refuses a fold, and its log changes by ``O(1)`` per step however crowded
the start (a conformal map's smallest triangles hold 1e-12 of the sphere). Each step solves
the damped normal equations ``(J^T J + lambda D) u = -J^T r`` in the points' tangent planes
with the sparse Cholesky of :mod:`conformap.linalg.factor`, the free totals by Woodbury.

``balance`` in [0, 1] is the share of the start's mean absolute log area ratio (of the chord
triangles, as the reports give it) to remove at the least angle error. The Gauss-Newton steps
cannot make large area changes where a step would fold a crowded neighbour, so the balance's
areas are reached first by :data:`STRETCH_STEPS` steps of :func:`~conformap.refine.stretch_to_area`
towards them: each triangle's log area moved the balance's share of the way from the start's to
its target. The descent then gives the angles back at the goal: the log-area rows' weight against
the angle rows' starts low and is raised step by step until the area error is at the goal,
lowered where it overshoots (:data:`AIM_BAND`), never above :data:`RATIO_HIGH`; balance 1 aims at
no area error from a higher start (:data:`FULL_START`), on the chord triangles' own areas once it is
nearly there (:data:`AREA_FALL`). The angle rows are never dropped: they
keep the triangles' shapes, without which an area-preserving map grows slivers whose planes
near the centre, where ``det`` and the chord area part. Below balance 1 the area rows weigh
:data:`PROXIMAL` more in the normal matrix (a proximal term in the log areas, zero at the point):
a step then changes each triangle's area in proportion to its own, and the fold guard, which cut
the low weights' steps to an eighth or less where the map crowds, cuts them less.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from conformap._compiled.kernels import in_threads, slice_cuts
from conformap._exceptions import OptionError
from conformap._numeric import cross_rows, dot_rows, tangent_frame
from conformap.backend import Backend, resolve_backend
from conformap.linalg.factor import SPDFactor
from conformap.linalg.laplacian import LowerPattern
from conformap.mesh.distortion import corner_angles, flipped_faces
from conformap.mesh.geometry import face_areas
from conformap.refine.energies import _corner_terms
from conformap.refine.stretch import StretchInfo, _area_error, stretch_to_area

__all__ = ["TradeInfo", "trade_angle_for_area", "area_shares", "RATIO_LOW", "RATIO_HIGH", "STRETCH_STEPS", "PROXIMAL"]

#: Steps of the stretch-energy iteration towards the balance's areas before the Gauss-Newton
#: descent (none for explicit weights).
STRETCH_STEPS = 6

#: The least and the most weight of the log-area rows over the angle rows' (per row, radians
#: against log units); balance 1 is the most.
RATIO_LOW = 1e-3
RATIO_HIGH = 30.0
#: A balance below 1 aims at its share of the start's mean absolute log area ratio removed: the area rows'
#: weight starts at :data:`RATIO_LOW` and is doubled after each step that leaves more than the upper
#: end of this band of the goal, halved after one below its lower end.
AIM_BAND = (0.75, 0.95)
AIM_GROWTH = 2.0
#: Balance 1 aims at no area error, from this weight (doubled each step up to :data:`RATIO_FULL`),
#: and keeps the least area error it meets: it stops once that is below :data:`AREA_TOL` and the
#: last step took less than :data:`AREA_FALL` of it away, or after :data:`STALL` steps that do not
#: lower it, none of them leaving less than :data:`PROGRESS` of the step before's (a descent still
#: coming down from above a start that was nearly there is not stalled). A map still halving its
#: error below :data:`AREA_TOL` goes on with the area rows on the chord triangles' areas, the
#: reports' measure: ``det`` is that area times the distance of the triangle's plane from the
#: centre, which a coarse mesh's few large triangles spread enough to stall on; ``det`` comes
#: first because, unlike the chord area, it bars folds.
FULL_START = 0.3
RATIO_FULL = 300.0
AREA_TOL = 0.02
AREA_FALL = 0.5
STALL = 3
PROGRESS = 0.9
#: Levenberg-Marquardt damping, a share of the normal matrix's diagonal.
DAMPING = 1e-4
#: A balance below 1 weighs the log-area rows this much more in the normal matrix than in the
#: objective: a proximal term in each triangle's log area, which damps every step in the
#: triangles' own scale, so that a crowded triangle's share of a step does not fold it.
PROXIMAL = 0.1
#: A step that lowers the objective by less than this fraction ends the descent.
TRADE_RTOL = 1e-4
#: Halvings of a step before the descent gives up.
HALVINGS = 30


@dataclass(frozen=True)
class TradeInfo:
    """What :func:`trade_angle_for_area` did: Gauss-Newton steps, the objective before and after,
    why it stopped (``"converged"``, ``"iterations"``, ``"blocked"`` or ``"balance 0"``), seconds
    in all and what the stretch-energy start did (None for explicit weights)."""

    iterations: int
    objective_start: float
    objective_end: float
    stopped: str
    seconds: float
    stretch: StretchInfo | None = None


@dataclass
class _State:
    """The points and what the residuals and their Jacobian need of them."""

    P: np.ndarray
    p: list
    det: np.ndarray
    c2: np.ndarray  # (m,) twice the chord triangles' areas
    normal: np.ndarray
    edges: list
    angle: np.ndarray  # (m, 3) angle errors
    area: np.ndarray  # (m,) centred log area ratios
    length: np.ndarray | None  # (m, 3) centred log length ratios of edges k -> k + 1 (None: no length rows)
    chord: float  # mean |log area ratio| of the chord triangles (the reports' figure)
    chord_rows: bool  # the area rows compare the chord triangles' areas, not det


@dataclass(frozen=True)
class _Targets:
    """What the residuals compare against: the surface's corner angles, log area shares and log edge
    lengths, and whether the area rows take the chord triangles' areas instead of ``det``."""

    theta: np.ndarray
    log_share: np.ndarray
    log_length: np.ndarray | None
    chord: bool = False


def _targets(V: np.ndarray, F: np.ndarray, share: np.ndarray, lengths: bool) -> _Targets:
    """The surface's corner angles, the log of each triangle's ``share`` of the total and, with
    ``lengths``, its log edge lengths."""
    log_length = None
    if lengths:
        E = [V[F[:, (k + 1) % 3]] - V[F[:, k]] for k in range(3)]
        log_length = 0.5 * np.log(np.stack([dot_rows(e, e) for e in E], axis=1))
    return _Targets(corner_angles(V, F), np.log(share / share.sum()), log_length)


def _state(P: np.ndarray, F: np.ndarray, target: _Targets) -> _State | None:
    """The residuals at ``P``, or None where a triangle is flipped (``det <= 0``)."""
    p, normal, c2, det = _corner_terms(P, F)
    if not np.all(det > 0):
        return None
    edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]]  # edge k from corner k to k + 1
    theta = np.stack([np.arctan2(c2, -dot_rows(edges[k], edges[(k + 2) % 3])) for k in range(3)], axis=1)
    la = np.log(c2 if target.chord else det) - target.log_share
    length = None
    if target.log_length is not None:
        ll = 0.5 * np.log(np.stack([dot_rows(e, e) for e in edges], axis=1)) - target.log_length
        length = ll - ll.mean()
    chord = float(np.abs(np.log(c2 / c2.sum()) - target.log_share).mean())
    angle, area = theta - target.theta, la - la.mean()
    return _State(P, p, det, c2, normal, edges, angle, area, length, chord, target.chord)


def _objective(s: _State, w: tuple[float, float, float]) -> float:
    E = w[0] * float(np.sum(s.angle**2)) + w[1] * float(np.sum(s.area**2))
    return E if s.length is None else E + w[2] * float(np.sum(s.length**2))


def _residuals(s: _State, w: tuple[float, float, float]) -> np.ndarray:
    """Each face's weighted residuals (m, R): three angle rows, the area row, then (with length rows)
    three edge rows."""
    parts = [np.sqrt(w[0]) * s.angle, np.sqrt(w[1]) * s.area[:, None]]
    return np.hstack(parts if s.length is None else [*parts, np.sqrt(w[2]) * s.length])


def _gradients(s: _State, w: tuple[float, float, float]) -> np.ndarray:
    """The gradients of :func:`_residuals` in each face's corners' points (m, R, 3, 3)."""
    m = len(s.det)
    G = np.zeros((m, 4 if s.length is None else 7, 3, 3))
    wa, wl = np.sqrt(w[0]), np.sqrt(w[1])
    # d(angle at k)/d p_k+1 = -(n x e_k)/|e_k|^2, d/d p_k+2 = -(n x e_k+2)/|e_k+2|^2, p_k the opposite sum
    g = [cross_rows(s.normal, e) / dot_rows(e, e)[:, None] for e in s.edges]
    for k in range(3):
        after, before = wa * g[k], wa * g[(k + 2) % 3]
        G[:, k, k] = after + before
        G[:, k, (k + 1) % 3] = -after
        G[:, k, (k + 2) % 3] = -before
    if s.chord_rows:
        _chord_gradients(s, w, G)
    else:
        p, scale = s.p, (wl / s.det)[:, None]
        for k in range(3):  # d log det / d p_k
            G[:, 3, k] = scale * cross_rows(p[(k + 1) % 3], p[(k + 2) % 3])
    if s.length is not None:
        wn = np.sqrt(w[2])
        for k, e in enumerate(s.edges):  # d log |e_k| / d p_k+1 = e_k / |e_k|^2, the opposite at p_k
            d = wn * e / dot_rows(e, e)[:, None]
            G[:, 4 + k, (k + 1) % 3] = d
            G[:, 4 + k, k] = -d
    return G


def _chord_gradients(s: _State, w: tuple[float, float, float], G: np.ndarray) -> None:
    """The area rows' gradients (``G[:, 3]``) where they compare the chord triangles' areas:
    d log |c| / d p_k = n x (p_k+2 - p_k+1) / |c|, ``c`` the chord triangle's normal times twice its area."""
    p, scale = s.p, (np.sqrt(w[1]) / s.c2)[:, None]
    for k in range(3):
        G[:, 3, k] = scale * cross_rows(s.normal, p[(k + 2) % 3] - p[(k + 1) % 3])


class _NormalEquations:
    """The Gauss-Newton steps of one descent. Every residual is one face's, so ``J^T J`` is a sum
    of 6 x 6 blocks (a face's three points in their tangent planes), added into the mesh's
    pattern laid out once; the sparse Cholesky's analysis is kept for every later step (CHOLMOD
    refactorises the numbers alone). ``fixed`` vertices do not move."""

    def __init__(self, F: np.ndarray, n: int, fixed: np.ndarray, backend: Backend, pattern: LowerPattern):
        self.F, self.n = np.ascontiguousarray(F, dtype=np.int64), n
        self.cholesky, self.kernels = backend.cholesky, backend.faces(len(F))
        self.free = np.ones(n)
        self.free[fixed] = 0.0
        self.dof = (2 * F[:, :, None] + np.arange(2)).reshape(len(F), 6)
        self.pairs = np.triu_indices(6)  # (a face's 21 pairs of its six unknowns)
        self.indptr, self.indices, self.slot = _block_pattern(F, n, pattern, self.pairs)
        self.diagonal = self.indptr[:-1]  # (each column's first row, in the lower triangle, is its own)
        self.factor = None
        self.work: dict[str, np.ndarray] = {}  # (the kernels' output arrays, kept: fresh ones cost page faults)

    def step(self, s: _State, w: tuple[float, float, float], proximal: float = 0.0) -> np.ndarray:
        """The Gauss-Newton step at ``s``, (n, 3) tangent vectors, the area rows weighing
        ``proximal`` more in ``J^T J`` than in ``J^T r`` (a proximal term, zero at ``s``)."""
        e1, e2 = tangent_frame(s.P)
        T = np.stack([e1, e2], axis=1) * self.free[:, None, None]  # (n, 2, 3)
        r = _residuals(s, w)
        if proximal:  # (the area rows' gradients at the larger weight, their residuals scaled back)
            r[:, 3] *= np.sqrt(w[1] / (w[1] + proximal))
            w = (w[0], w[1] + proximal, w[2])
        H, g, U = _blocks(s, w, r, T, self.F, self.pairs, self.kernels, self.work)
        size = 2 * self.n
        data = np.bincount(self.slot.ravel(), weights=H.ravel(), minlength=len(self.indices))
        d = data[self.diagonal]
        data[self.diagonal] += DAMPING * d + 1e-12 * d.mean() + (d == 0)  # (a fixed point's empty column: 1)
        L = sp.csc_matrix((data, self.indices, self.indptr), shape=(size, size))
        dof = self.dof.ravel()
        g = np.bincount(dof, weights=g.ravel(), minlength=size)
        # centred rows: each group's mean direction u is taken out (H - U U^T, Woodbury)
        groups = 1 if r.shape[1] == 4 else 2
        U = np.stack(
            [
                np.bincount(dof, weights=U[:, k].ravel(), minlength=size) / np.sqrt(len(self.F) * (1 + 2 * k))
                for k in range(groups)
            ],
            axis=1,
        )
        if self.factor is None:
            self.factor = SPDFactor.from_lower(L, "the trade-off's normal equations", self.cholesky)
        else:
            self.factor.refactor_lower(L)
        x = -self._woodbury(g, U)
        return x[0::2, None] * T[:, 0] + x[1::2, None] * T[:, 1]

    def _woodbury(self, b: np.ndarray, U: np.ndarray) -> np.ndarray:
        """``(A - U U^T)^-1 b`` with ``A`` the matrix factorised last."""
        X = self.factor.solve(np.column_stack([b, U]))
        Ab, AU = X[:, 0], X[:, 1:]
        return Ab + AU @ np.linalg.solve(np.eye(U.shape[1]) - U.T @ AU, U.T @ Ab)


def _block_pattern(F: np.ndarray, n: int, pattern: LowerPattern, pairs) -> tuple[np.ndarray, ...]:
    """The lower triangle's pattern (CSC) of a matrix on each vertex's two tangent unknowns
    (``2 v``, ``2 v + 1``) with the mesh's vertex ``pattern`` in 2 x 2 blocks, and each face's
    slot (m, 21) for the ``pairs`` of its six unknowns. A vertex column's rows ``[v, i, j, ...]``
    become ``[2v, 2v + 1, 2i, 2i + 1, ...]`` in column ``2v`` and ``[2v + 1, 2i, 2i + 1, ...]`` in
    ``2v + 1``, so every slot follows from the vertex pattern's, with no sort."""
    ip, ix = pattern.indptr.astype(np.int64), pattern.indices.astype(np.int64)
    off = np.diff(ip) - 1  # (each vertex column's rows below the diagonal)
    indptr = np.zeros(2 * n + 1, dtype=np.int64)
    indptr[1::2], indptr[2::2] = 2 + 2 * off, 1 + 2 * off
    indptr = np.cumsum(indptr)
    even, odd = indptr[:-1:2], indptr[1::2]
    v = np.arange(n)
    indices = np.empty(indptr[-1], dtype=np.int64)
    indices[even], indices[even + 1], indices[odd] = 2 * v, 2 * v + 1, 2 * v + 1
    col = np.repeat(v, np.diff(ip))
    below = np.flatnonzero(np.arange(len(ix)) != ip[col])
    k = below - ip[col[below]] - 1
    for start in (even + 2, odd + 1):
        at = start[col[below]] + 2 * k
        indices[at], indices[at + 1] = 2 * ix[below], 2 * ix[below] + 1
    slots, edge = np.empty((len(F), len(pairs[0])), dtype=np.int64), pattern.edge_slots()
    for p, (a, b) in enumerate(zip(*pairs, strict=True)):
        ka, kb, ca, cb = a // 2, b // 2, a % 2, b % 2
        if ka == kb:  # (a vertex's own 2 x 2 block: (0, 0), (1, 0), (1, 1))
            slots[:, p] = (even if ca == 0 else odd)[F[:, ka]] + (cb - ca if ca == 0 else 0)
            continue
        va, vb = F[:, ka], F[:, kb]
        first = va < vb
        vc, cc, cr = np.where(first, va, vb), np.where(first, ca, cb), np.where(first, cb, ca)
        at = edge[:, 3 - ka - kb] - ip[vc] - 1
        slots[:, p] = np.where(cc == 0, even[vc] + 2, odd[vc] + 1) + 2 * at + cr
    return indptr, indices, slots


def _blocks(s: _State, w, r: np.ndarray, T: np.ndarray, F: np.ndarray, pairs, kernels, work) -> tuple[np.ndarray, ...]:
    """Each face's share of ``J^T J`` (m, 21: the upper triangle of its 6 x 6 block), of ``J^T r``
    (m, 6) and its area row and summed length rows (m, 2, 6), ``J`` the gradients of the residuals
    ``r`` in the points' tangent frames ``T`` (n, 2, 3): the compiled kernel's, into the arrays of
    ``work`` (made there on the first call), or numpy's."""
    m = len(r)
    if kernels is not None:  # (each face's rows its own: in threads over slices of the faces)
        P, T, r, cuts = np.ascontiguousarray(s.P), np.ascontiguousarray(T), np.ascontiguousarray(r), slice_cuts(m)
        sw = np.sqrt(np.asarray(w, dtype=float))
        shapes = {"G": (m, r.shape[1], 3, 3), "H": (m, 21), "g": (m, 6), "U": (m, 2, 6)}
        for k, shape in shapes.items():
            if k not in work or work[k].shape != shape:
                work[k] = np.empty(shape)
        G, H, g, U = (work[k] for k in shapes)
        in_threads(lambda a, b, _: kernels.trade_gradients(P, F[a:b], sw, G[a:b]), cuts)
        if s.chord_rows:
            _chord_gradients(s, w, G)
        in_threads(lambda a, b, _: kernels.normal_blocks(G[a:b], F[a:b], T, r[a:b], H[a:b], g[a:b], U[a:b]), cuts)
        return H, g, U
    J = np.einsum("mrkx,mkcx->mrkc", _gradients(s, w), T[F]).reshape(m, r.shape[1], 6)
    H = np.einsum("mri,mrj->mij", J, J)[:, pairs[0], pairs[1]]
    U = np.stack([J[:, 3], J[:, 4:].sum(axis=1)], axis=1)
    return H, (J * r[:, :, None]).sum(axis=1), U


def trade_angle_for_area(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    balance: float | None = None,
    *,
    weights: tuple[float, float, float] | None = None,
    fixed: np.ndarray | None = None,
    density: np.ndarray | None = None,
    iterations: int = 60,
    pattern: LowerPattern | None = None,
    factor: SPDFactor | None = None,
    backend: Backend | None = None,
) -> tuple[np.ndarray, TradeInfo]:
    """Move a bijective sphere map towards equal areas, ``balance`` from 0 (as it is) to 1.

    Gauss-Newton on the mean square corner-angle error (radians), the mean square centred log
    area ratio and, where weighted, the mean square centred log edge-length ratio, each times
    its weight; every step keeps every triangle's orientation. With a ``balance``, a few
    stretch-energy steps towards the balance's areas come first (:data:`STRETCH_STEPS`).

    Parameters
    ----------
    V : (n, 3) float array, the surface
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array of unit vectors, no flipped triangle
    balance : float in [0, 1], optional
        The share of the start's mean absolute log area ratio to remove (the area weight found as the
        descent goes, up to :data:`RATIO_HIGH`); give this or ``weights``.
    weights : (3,) floats >= 0, optional
        The angle, area and length terms' weights, held through the descent, instead of a balance.
    fixed : int array, optional
        Vertices that keep their place (the chosen poles).
    density : (n,) float array > 0, optional
        The area each part of the surface should get, in proportion: a triangle's share of the
        sphere aims at its share of ``sum(area * density)``, its density the mean of its
        vertices' (default uniform).
    iterations : int
        Gauss-Newton steps at most.
    pattern : LowerPattern, optional
        The mesh's Laplacian pattern, where the caller has it (the normal equations' follows from it).
    factor : SPDFactor, optional
        A factorisation of that pattern whose analysis the stretch-energy steps reuse.
    backend : Backend, optional
        Whose sparse Cholesky the steps use (default the environment's).

    Returns
    -------
    S2 : (n, 3) float array of unit vectors, no flipped triangle (``S`` itself for balance 0)
    info : TradeInfo

    Raises
    ------
    ValueError
        For a balance outside [0, 1], weights that are not three non-negative numbers, both or
        neither, or a map with flipped triangles.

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
    w = _weights(balance, weights)
    V, F, P = np.asarray(V, dtype=float), np.asarray(F), np.array(S, dtype=float)
    if flipped_faces(P, F).size:
        raise ValueError(f"trade_angle_for_area needs a map without flipped triangles; {flipped_faces(P, F).size} are")
    if w[1] == 0 and w[2] == 0:
        return P, TradeInfo(0, 0.0, 0.0, "balance 0", time.perf_counter() - t0)
    m = len(F)
    share = area_shares(face_areas(V, F), F, len(V), density)
    target = _targets(V, F, share, w[2] > 0)
    fixed = np.zeros(0, dtype=np.int64) if fixed is None else np.asarray(fixed, dtype=np.int64)
    pattern = LowerPattern(F, len(P)) if pattern is None else pattern
    backend = resolve_backend() if backend is None else backend
    goal = stretch = None
    if weights is None:
        area = face_areas(P, F)
        goal = (1.0 - balance) * _area_error(area, share / share.sum())  # (the start's chord area error)
        aim = share * (area / share) ** (1.0 - balance)  # (balance 1: share itself)
        kw = {"fixed": fixed, "pattern": pattern, "factor": factor, "backend": backend}
        P, stretch = stretch_to_area(F, P, aim, STRETCH_STEPS, **kw)
    s = _state(P, F, target)
    ratio = w[1] if goal is None else RATIO_LOW if balance < 1 else FULL_START

    def scaled(ratio):
        return (w[0] / (3 * m), ratio / m, w[2] / (3 * m))

    E0 = E = _objective(s, scaled(ratio))
    normal = _NormalEquations(F, len(P), fixed, backend, pattern)
    proximal = PROXIMAL / m if goal is not None and balance < 1 else 0.0
    high = RATIO_FULL if balance == 1 else RATIO_HIGH
    least = _Least(s)
    stopped, it = "iterations", 0
    for it in range(1, iterations + 1):
        ws = scaled(ratio)
        found, E2 = _line_search(s, normal.step(s, ws, proximal), E, ws, F, fixed, target)
        if found is None:
            stopped, it = "blocked", it - 1
            break
        before, s, gain, E = s.chord, found, (E - E2) / E, E2
        if balance == 1:
            done, s, target = least.after(before, s, target, F)
            if done:
                stopped = "converged"
                break
            E = _objective(s, scaled(ratio))  # (the same, or on the chord areas from here)
        if goal is not None:
            new = _next_ratio(ratio, s.chord, goal, high)
            if new != ratio:
                ratio, E = new, _objective(s, scaled(new))
                continue
        if gain < TRADE_RTOL:
            stopped = "converged"
            break
    s, E = (least.best, _objective(least.best, scaled(ratio))) if balance == 1 else (s, E)
    return s.P, TradeInfo(it, E0, E, stopped, time.perf_counter() - t0, stretch)


class _Least:
    """Balance 1's stop: the least area error met, the steps since, and the switch of the area rows
    to the chord triangles' areas while a step below :data:`AREA_TOL` still halves it."""

    def __init__(self, s: _State):
        self.best, self.since = s, 0

    def after(self, before: float, s: _State, target: _Targets, F: np.ndarray) -> tuple[bool, _State, _Targets]:
        """Whether to stop after a step from area error ``before`` to ``s``, and the state and
        targets to go on with."""
        stalled = 0 if s.chord < PROGRESS * before else self.since + 1  # (still coming down: no stall)
        self.best, self.since = (s, 0) if s.chord < self.best.chord else (self.best, stalled)
        below = self.best.chord < AREA_TOL
        if self.since >= STALL or (below and s.chord > AREA_FALL * before):
            return True, s, target
        if below and not target.chord:
            target = replace(target, chord=True)
            s = _state(s.P, F, target)
        return False, s, target


def _line_search(s: _State, D: np.ndarray, E: float, ws, F: np.ndarray, fixed: np.ndarray, target: _Targets):
    """The first of the step ``D``'s halvings that lowers the objective below ``E`` (no triangle flipped),
    and its objective; ``(None, E)`` if none does."""
    t = 1.0
    for _ in range(HALVINGS):
        Q = s.P + t * D
        Q /= np.linalg.norm(Q, axis=1, keepdims=True)
        Q[fixed] = s.P[fixed]  # (unmoved, not renormalised)
        q = _state(Q, F, target)
        E2 = np.inf if q is None else _objective(q, ws)
        if E2 < E:
            return q, E2
        t *= 0.5
    return None, E


def _next_ratio(ratio: float, area: float, goal: float, high: float) -> float:
    """The area rows' next weight: raised while ``area`` is above the goal's band, lowered below it."""
    new = ratio
    if area > goal * AIM_BAND[1]:
        new = ratio * AIM_GROWTH
    elif area < goal * AIM_BAND[0]:
        new = ratio / AIM_GROWTH
    return min(max(new, RATIO_LOW), high)


def area_shares(areas: np.ndarray, F: np.ndarray, n: int, density=None) -> np.ndarray:
    """The area each triangle should get, in proportion: its ``areas`` entry times the mean of its
    vertices' ``density`` (checked), or ``areas`` itself without one."""
    return areas if density is None else areas * checked_density(density, n)[F].mean(axis=1)


def checked_density(density, n: int) -> np.ndarray:
    """Per-vertex density weights as floats, or an OptionError (a ValueError) naming what is wrong."""
    d = np.asarray(density, dtype=float)
    if d.shape != (n,):
        raise OptionError(f"density must have one value per vertex ({n}), got shape {d.shape}")
    bad = np.flatnonzero(~(np.isfinite(d) & (d > 0)))
    if bad.size:
        first = ", ".join(map(str, bad[:5]))
        raise OptionError(f"density must be finite and above 0; {bad.size} vertices are not (first: {first})")
    return d


def _weights(balance: float | None, weights) -> tuple[float, float, float]:
    if (balance is None) == (weights is None):
        raise ValueError("give a balance or weights (angle, area, length), one of them")
    if weights is None:
        if not 0.0 <= balance <= 1.0:
            raise ValueError(f"balance must be from 0 to 1, got {balance!r}")
        return (1.0, RATIO_HIGH if balance > 0 else 0.0, 0.0)
    w = np.asarray(weights, dtype=float).ravel()
    if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(
            f"weights must be three numbers >= 0 (angle, area, length), got {np.asarray(weights).tolist()}"
        )
    if w[0] == 0 and w[1] > 0:
        raise ValueError("an area weight needs an angle weight above 0: without it the triangles lose their shapes")
    return (float(w[0]), float(w[1]), float(w[2]))
