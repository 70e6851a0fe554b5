"""A fill-reducing elimination order for the sparse Cholesky factorisations of a mesh's matrices.

CHOLMOD orders by approximate minimum degree (AMD) unless given an order. On large meshes a
nested dissection does better: cut the mesh in two by a small set of vertices (a separator),
order each half first, recursively, and the separator last. Elimination then fills in only
within the halves and the separators, and a closed surface of ``n`` vertices has separators of
about ``sqrt(n)`` vertices. :func:`geometric_nested_dissection` finds them from the vertex
positions, by coordinate bisection (no graph partitioner): the cut of each part is the plane
halfway across its longest extent, its separator the vertices on one side with an edge across.
On large meshes it costs less fill-in than AMD, nearly as little as METIS's nested dissection
at a fraction of its time; see :data:`conformap.maps.sphere.ORDER_MIN_VERTICES` for where the map uses it.

The faces' order matters too, to memory rather than to fill-in: every pass over the faces (the
cotangents, the refinement's angle loss and orientation tests) gathers its corners' points, and
where consecutive faces lie far apart each gather misses the cache. Subdivided and generated
meshes number their faces so (each split writes its four children in four blocks), as do some
scans (armadillo's); the brains of ../shared and FreeSurfer's fsaverage5 do not.
:func:`spatial_face_order` puts such faces in Z-curve (Morton) order of their centroids, for the
sphere and disk maps to work in (:class:`conformap.SphereMapper`, :func:`conformap.disk_map`);
:func:`spatial_layout` also renumbers the vertices in the order those faces first use them (both
maps), which matters where the input's vertex numbers lack locality as well (scans, and
meshes subdivided from them).
"""

from __future__ import annotations

import numpy as np

from conformap._compiled import kernels as _kernels
from conformap._compiled.mesh_kernels import MORTON_SPREAD
from conformap._numeric import inverse_permutation
from conformap.backend import resolve_backend

__all__ = [
    "geometric_nested_dissection",
    "spatial_face_order",
    "first_use_order",
    "spatial_layout",
    "morton_codes",
    "LEAF_SIZE",
    "LAYOUT_MIN_FACES",
    "LAYOUT_SHARE",
]

#: Parts of at most this many vertices are not cut further (their order inside is the input's).
LEAF_SIZE = 64
#: Meshes of fewer faces keep their numbers (those of the compiled kernels,
#: :data:`conformap._compiled.kernels.MIN_FACES`: smaller ones fit in the cache either way).
LAYOUT_MIN_FACES = _kernels.MIN_FACES
#: ... and so do those where at least this share of consecutive faces share a vertex (a local order
#: already: the 151k-vertex brain 0.74, FreeSurfer's fsaverage5 0.80, Morton order about 0.8; a
#: subdivided mesh 0.000-0.006).
LAYOUT_SHARE = 0.5
#: Bits per axis of :func:`morton_codes` (3 x 21 = 63 bits of a uint64).
MORTON_BITS = 21


def geometric_nested_dissection(
    points: np.ndarray, indptr: np.ndarray, indices: np.ndarray, leaf: int = LEAF_SIZE
) -> np.ndarray:
    """An elimination order of a mesh's vertices by recursive coordinate bisection.

    Parameters
    ----------
    points : (n, 3) float array
        The vertex positions.
    indptr, indices : int arrays
        The graph in compressed columns: ``indices[indptr[j]:indptr[j + 1]]`` are neighbours of
        ``j`` (each edge given once or twice, the diagonal allowed), e.g. a lower triangle's
        (:class:`conformap.linalg.laplacian.LowerPattern`).
    leaf : int
        Parts this small are not cut.

    Returns
    -------
    order : (n,) int array
        A permutation of ``range(n)``: ``order[k]`` is the vertex eliminated ``k``-th.

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> from conformap.linalg.laplacian import LowerPattern
    >>> V, F = gallery.icosphere(3)
    >>> P = LowerPattern(F, len(V))
    >>> order = geometric_nested_dissection(V, P.indptr, P.indices, leaf=16)
    >>> bool(np.array_equal(np.sort(order), np.arange(len(V))))
    True
    """
    X = np.asarray(points, dtype=float)
    n = len(X)
    u = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    v = np.asarray(indices, dtype=np.int64)
    keep = u != v
    u, v = u[keep], v[keep]  # (the edges, the diagonal left out)
    perm = np.arange(n, dtype=np.int64)  # perm[position] = vertex; each part a range of positions
    kernels = resolve_backend().points(n)
    if kernels is not None:  # (655k vertices: 1.1 s in numpy)
        start, adj = np.zeros(n + 1, dtype=np.int64), np.empty(2 * len(u), dtype=np.int64)
        kernels.both_ways(u, v, start, adj)
        kernels.nested_dissection(np.ascontiguousarray(X), start, adj, int(leaf), perm)
        return perm
    node = np.zeros(n, dtype=np.int64)  # each vertex's part (-1 once placed for good)
    lo, hi = np.array([0]), np.array([n])  # the ranges of the parts still to cut
    while len(lo):
        big = hi - lo > leaf
        node[perm[_ranges(lo[~big], hi[~big])]] = -1  # (small parts stay as they are)
        lo, hi = lo[big], hi[big]
        if not len(lo):
            break
        pos = _ranges(lo, hi)
        part = np.repeat(np.arange(len(lo)), hi - lo)
        node[perm[pos]] = part
        P = X[perm[pos]]
        starts = np.concatenate([[0], np.cumsum(hi - lo)[:-1]])
        low, high = np.minimum.reduceat(P, starts), np.maximum.reduceat(P, starts)
        axis = np.argmax(high - low, axis=1)
        mid = 0.5 * (low + high)[np.arange(len(lo)), axis]
        side = np.zeros(n, dtype=np.int8)
        side[perm[pos]] = P[np.arange(len(pos)), axis[part]] >= mid[part]
        # the separator: the right-hand ends of the edges that cross a part's cut
        inside = (node[u] >= 0) & (node[u] == node[v])
        u, v = u[inside], v[inside]
        cross = side[u] != side[v]
        key = side.copy()
        key[np.where(side[u[cross]] == 1, u[cross], v[cross])] = 2
        k = key[perm[pos]]
        counts = np.stack([np.bincount(part, k == c, len(lo)).astype(np.int64) for c in range(3)])
        # each part's vertices in the order left, right, separator (stable within each)
        offset = lo[part] + np.concatenate([np.zeros((1, len(lo)), np.int64), np.cumsum(counts, axis=0)[:2]])[k, part]
        rank = np.empty(len(pos), dtype=np.int64)
        for c in range(3):
            sel = k == c
            first = np.cumsum(counts[c]) - counts[c]  # (the rank of each part's first such vertex)
            rank[sel] = np.arange(int(sel.sum())) - first[part[sel]]
        perm[offset + rank] = perm[pos].copy()
        placed = perm[_ranges(lo + counts[0] + counts[1], hi)]
        node[placed] = -1
        split = (counts[0] > 0) & (counts[1] > 0)  # (a part all on one side is not cut again)
        node[perm[_ranges(lo[~split], hi[~split])]] = -1
        lo, n0, n1 = lo[split], counts[0][split], counts[1][split]
        lo, hi = np.concatenate([lo, lo + n0]), np.concatenate([lo + n0, lo + n0 + n1])
    return perm


def _ranges(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The integers of the ranges ``[lo[k], hi[k])``, concatenated."""
    sizes = hi - lo
    if not len(sizes) or not sizes.sum():
        return np.zeros(0, dtype=np.int64)
    return np.repeat(lo - np.concatenate([[0], np.cumsum(sizes)[:-1]]), sizes) + np.arange(sizes.sum())


def spatial_face_order(V: np.ndarray, F: np.ndarray) -> np.ndarray | None:
    """The faces in Z-curve order of their centroids, or None where their own order is kept.

    Kept for meshes of fewer than :data:`LAYOUT_MIN_FACES` faces and for those whose consecutive
    faces share a vertex at least :data:`LAYOUT_SHARE` of the time. (A subdivided mesh's
    vertices, numbered by subdivision, lie near their faces' numbers already; where they do not,
    :func:`spatial_layout` renumbers them too.)

    Parameters
    ----------
    V : (n, 3) float array, finite
    F : (m, 3) int array

    Returns
    -------
    order : (m,) int array or None
        ``F[order]`` are the faces in Z-curve order (ties in the input's order).

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.bumpy_sphere(7)  # (327,680 faces, numbered by subdivision)
    >>> order = spatial_face_order(V, F)
    >>> bool(_neighbour_share(F) < 0.01), bool(_neighbour_share(F[order]) > 0.7)
    (True, True)
    >>> spatial_face_order(*gallery.bumpy_sphere(4)) is None  # (5120 faces)
    True
    """
    F = np.asarray(F)
    if len(F) < LAYOUT_MIN_FACES or _neighbour_share(F) >= LAYOUT_SHARE:
        return None
    V = np.asarray(V, dtype=float)
    lo, span = _cube(V)  # (of the vertices: the corner sums lie in the cube three times its size)
    kernels = resolve_backend().faces(len(F))
    if kernels is None:
        codes = morton_codes(V[F[:, 0]] + V[F[:, 1]] + V[F[:, 2]], 3.0 * lo, 3.0 * span)
    else:  # (the same codes in one pass)
        codes = np.empty(len(F), dtype=np.uint64)
        factor, top = _scale(3.0 * span)
        kernels.corner_sum_codes(
            np.ascontiguousarray(V), np.ascontiguousarray(F, dtype=np.int64), 3.0 * lo, factor, float(top), codes
        )
    return np.argsort(codes, kind="stable")


def first_use_order(F: np.ndarray, n: int) -> np.ndarray:
    """The vertices ``0 .. n - 1`` in the order the faces first use them (unused ones last, in order).

    After :func:`spatial_face_order`, the faces' corners then lie close together in memory too.

    Parameters
    ----------
    F : (m, 3) int array
    n : int

    Returns
    -------
    order : (n,) int array, a permutation: ``order[k]`` is the ``k``-th vertex used

    Examples
    --------
    >>> first_use_order(np.array([[3, 1, 4], [1, 5, 0]]), 6).tolist()
    [3, 1, 4, 5, 0, 2]
    """
    F = np.ascontiguousarray(F, dtype=np.int64)
    kernels = resolve_backend().faces(len(F))
    if kernels is not None:  # (one pass; numpy's minimum.at and argsort: 0.13 s at 655k vertices)
        seen, order = np.zeros(n, dtype=np.bool_), np.empty(n, dtype=np.int64)
        k = kernels.first_use(F, seen, order)
        order[k:] = np.flatnonzero(~seen)
        return order
    flat = F.ravel()
    first = np.full(n, flat.size, dtype=np.int64)
    np.minimum.at(first, flat, np.arange(flat.size))
    return np.argsort(first, kind="stable")


def spatial_layout(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The mesh in a cache-friendly numbering where its own has no locality (else as it is).

    The faces in Z-curve order (:func:`spatial_face_order`) and the vertices renumbered in the
    order those faces first use them (:func:`first_use_order`): every pass over
    the faces then gathers its corners from nearby memory.

    Parameters
    ----------
    V : (n, 3) float array, finite
    F : (m, 3) int array

    Returns
    -------
    V2 : (n, 3) float array
        ``V[vertex_order]`` (``V`` itself where nothing changes).
    F2 : (m, 3) int array
        The faces ``F[face_order]`` in the new vertex numbers (``F`` itself where nothing changes).
    face_order, vertex_order : (m,) and (n,) int arrays, or None
        The input's number of each row of ``F2`` and of each vertex of ``V2``; both None where the
        mesh keeps its numbers.

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.bumpy_sphere(7)
    >>> V2, F2, faces, verts = spatial_layout(V, F)
    >>> bool(np.array_equal(verts[F2], F[faces])), bool(np.array_equal(V2, V[verts]))
    (True, True)
    >>> spatial_layout(*gallery.bumpy_sphere(4))[2] is None  # (5120 faces: as they are)
    True
    """
    face_order = spatial_face_order(V, F)
    if face_order is None:
        return V, F, None, None
    F2 = np.asarray(F)[face_order]
    vertex_order = first_use_order(F2, len(V))
    return np.asarray(V)[vertex_order], inverse_permutation(vertex_order)[F2], face_order, vertex_order


def _neighbour_share(F: np.ndarray) -> float:
    """The share of consecutive faces with a vertex in common."""
    if len(F) < 2:
        return 1.0
    a, b = F[:-1], F[1:]
    shared = np.zeros(len(a), dtype=bool)
    for i in range(3):
        for j in range(3):
            shared |= a[:, i] == b[:, j]
    return float(shared.mean())


def morton_codes(X: np.ndarray, lo: np.ndarray | None = None, span: float | None = None) -> np.ndarray:
    """Z-curve (Morton) codes of points (k, 3): each coordinate scaled to :data:`MORTON_BITS` bits
    of a cube (default the points' bounding cube: corner ``lo``, side ``span``), the three
    interleaved, as uint64 (k,).

    Examples
    --------
    >>> morton_codes(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])).tolist()
    [0, 1317624576693539401, 2635249153387078802, 5270498306774157604]
    """
    X = np.asarray(X, dtype=float)
    if lo is None or span is None:
        lo, span = _cube(X)
    factor, top = _scale(span)
    q = np.clip((X - lo) * factor, 0.0, top).astype(np.uint64)
    return _spread(q[:, 0]) | (_spread(q[:, 1]) << np.uint64(1)) | (_spread(q[:, 2]) << np.uint64(2))


def _cube(X: np.ndarray) -> tuple[np.ndarray, float]:
    """The bounding cube of points (k, 3): its lowest corner and its side."""
    if not len(X):
        return np.zeros(3), 0.0
    lo = X.min(axis=0)
    return lo, float((X.max(axis=0) - lo).max())


def _scale(span: float) -> tuple[float, int]:
    """The factor from a cube's side to :data:`MORTON_BITS`-bit integers, and the largest of them."""
    top = (1 << MORTON_BITS) - 1
    return (top / span if span > 0 else 0.0), top


def _spread(x: np.ndarray) -> np.ndarray:
    """The 21 low bits of each ``x`` moved to every third bit (bit ``i`` to bit ``3 i``)."""
    x = x & np.uint64(0x1FFFFF)
    for shift, mask in MORTON_SPREAD:
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x
