"""A fill-reducing elimination order for the sparse Cholesky factorisations of a mesh's matrices.

CHOLMOD orders by approximate minimum degree (AMD) unless given an order. On large meshes a
nested dissection does better: cut the mesh in two by a small set of vertices (a separator),
order each half first, recursively, and the separator last. Elimination then fills in only
within the halves and the separators, and a closed surface of ``n`` vertices has separators of
about ``sqrt(n)`` vertices. :func:`geometric_nested_dissection` finds them from the vertex
positions, by coordinate bisection (no graph partitioner): the cut of each part is the plane
halfway across its longest extent, its separator the vertices on one side with an edge across.
Measured on a 655,362-vertex bumpy sphere (2 cores, CHOLMOD through cvxopt): the numeric
factorisation 2.2 s after AMD, 1.2 s after this order (0.27 s to find with the compiled kernel of
the ``fast`` extra, 1.1 s in numpy), 1.0 s after METIS's nested dissection (pymetis, whose order
took 4 s); see :data:`conformap.sphere.ORDER_MIN_VERTICES` for where the map uses it.
"""

from __future__ import annotations

import numpy as np

from . import _kernels

__all__ = ["geometric_nested_dissection", "LEAF_SIZE"]

#: Parts of at most this many vertices are not cut further (their order inside is the input's).
LEAF_SIZE = 64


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
        (:class:`conformap.laplacian.LowerPattern`).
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
    >>> from conformap.laplacian import LowerPattern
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
    kernels = _kernels.available_points(n)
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
