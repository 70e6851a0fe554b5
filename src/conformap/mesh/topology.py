"""The combinatorics of a triangle mesh: edges, boundary loops, components, fans, edge paths.

Plain arrays in and out (``F`` int (m, 3)); nothing here checks the mesh or changes it."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import scipy.sparse as sp

from conformap.backend import resolve_backend


def edges(F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique undirected edges of a triangle mesh.

    Parameters
    ----------
    F : (m, 3) int array

    Returns
    -------
    E : (k, 2) int array
        Unique edges, ``E[:, 0] < E[:, 1]``.
    he_edge : (3m,) int array
        For half-edge ``3*f + c`` (from ``F[f, c]`` to ``F[f, (c+1) % 3]``) its row in ``E``.
    count : (k,) int array
        Number of faces using each edge.

    Examples
    --------
    >>> import numpy as np
    >>> E, he, count = edges(np.array([[0, 1, 2], [0, 2, 3]]))
    >>> E.tolist(), count.tolist()
    ([[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]], [1, 2, 1, 1, 1])
    """
    F = np.asarray(F, dtype=np.int64)
    src = F.ravel()
    dst = np.roll(F, -1, axis=1).ravel()
    lo, hi = np.minimum(src, dst), np.maximum(src, dst)
    n = int(F.max()) + 1 if F.size else 0
    kernels = resolve_backend().faces(len(F))
    if kernels is None or not n:
        E_keys, he_edge, count = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
        E = np.stack([E_keys // n, E_keys % n], axis=1) if n else np.zeros((0, 2), np.int64)
        return E, he_edge.ravel(), count
    return distinct_pairs(lo, hi, n, kernels)


def distinct_pairs(
    lo: np.ndarray, hi: np.ndarray, n: int, kernels: SimpleNamespace
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct pairs ``(lo[i], hi[i])`` in order, which of them each ``i`` is, and how often each occurs.

    As ``np.unique`` of the keys ``lo * n + hi`` with its inverse and counts, by two counting sorts
    and one pass over the runs (the compiled ``kernels``): :func:`edges` and
    :class:`conformap.linalg.laplacian.LowerPattern` number a mesh's edges so.
    """
    order = stable_order(lo, n, stable_order(hi, n, kernels=kernels), kernels)  # (by lo, then hi)
    h = len(order)
    which, P, count = np.empty(h, np.int64), np.empty((h, 2), np.int64), np.empty(h, np.int64)
    k = kernels.runs(np.ascontiguousarray(lo), np.ascontiguousarray(hi), order, which, P, count)
    # (views of the first k rows, not copies: the rest of each buffer was never written, so never
    # mapped in, and copying the rows to fresh memory cost 0.3-0.7 s a call at 1.28M vertices)
    return P[:k], which, count[:k]


def stable_order(
    keys: np.ndarray, nkeys: int, order: np.ndarray | None = None, kernels: SimpleNamespace | None = None
) -> np.ndarray:
    """``order`` (default all of ``keys``' indices) stably sorted by ``keys[order]``, integers in ``[0, nkeys)``.

    ``np.argsort(keys[order], kind="stable")`` taken back to ``order``'s indices; a counting sort
    with ``kernels`` (:meth:`conformap.backend.Backend.faces`'s for the caller's mesh; on a large mesh
    several times faster than ``np.unique``'s sort).
    """
    keys = np.ascontiguousarray(keys, dtype=np.int64)
    order = np.arange(len(keys), dtype=np.int64) if order is None else np.ascontiguousarray(order, dtype=np.int64)
    if kernels is None:
        return order[np.argsort(keys[order], kind="stable")]
    out = np.empty_like(order)
    kernels.counting_order(keys, int(nkeys), order, out)
    return out


def component_labels(a: np.ndarray, b: np.ndarray, count: int, kernels: SimpleNamespace | None = None) -> np.ndarray:
    """The connected component of each of ``count`` nodes linked by ``a[i] - b[i]``, (count,) labels.

    Numbered in the order of each component's smallest node, as scipy's ``connected_components``
    numbers them; by union-find with ``kernels`` (see :func:`stable_order`).
    """
    if kernels is None:
        from scipy.sparse.csgraph import connected_components  # (0.08-0.14 s to import: see conformap.linalg.solve)

        g = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(count, count))
        return connected_components(g, directed=False)[1]
    roots = np.arange(count, dtype=np.int64)
    kernels.component_roots(np.ascontiguousarray(a, dtype=np.int64), np.ascontiguousarray(b, dtype=np.int64), roots)
    rank = np.cumsum(roots == np.arange(count)) - 1  # (a component's root is its smallest node)
    return rank[roots]


def boundary_loops(F: np.ndarray, edge_data: tuple | None = None) -> list[np.ndarray]:
    """The boundary loops of a manifold triangle mesh, largest first.

    Each loop lists its vertices in the direction of its faces' half-edges, so for
    counter-clockwise faces the surface lies to the loop's left.

    Parameters
    ----------
    F : (m, 3) int array, edge-manifold, without pinched boundary vertices
    edge_data : tuple, optional
        :func:`edges` of ``F``, when already at hand.

    Returns
    -------
    loops : list of (k,) int arrays

    Examples
    --------
    >>> import numpy as np
    >>> [loop.tolist() for loop in boundary_loops(np.array([[0, 1, 2], [0, 2, 3]]))]
    [[0, 1, 2, 3]]
    """
    F = np.asarray(F, dtype=np.int64)
    _, he_edge, count = edges(F) if edge_data is None else edge_data
    on_boundary = count[he_edge] == 1
    src = F.ravel()[on_boundary]
    dst = np.roll(F, -1, axis=1).ravel()[on_boundary]
    if not src.size:
        return []
    nxt = np.full(int(F.max()) + 1, -1, np.int64)
    nxt[src] = dst
    seen = np.zeros(len(nxt), bool)
    loops = []
    for start in src:  # (a walk per loop: boundaries are short next to the mesh)
        if seen[start]:
            continue
        loop, v = [], int(start)
        while not seen[v] and v >= 0:
            seen[v] = True
            loop.append(v)
            v = int(nxt[v])
        loops.append(np.array(loop, np.int64))
    return sorted(loops, key=len, reverse=True)


def boundary_loop_sizes(F: np.ndarray, n: int | None = None, edge_data: tuple | None = None) -> np.ndarray:
    """The edges of each boundary loop, largest first: loops are the components of the boundary edges'
    graph, so any mesh has them (non-manifold ones too, unlike :func:`boundary_loops`).

    Parameters
    ----------
    F : (m, 3) int array
    n : int, optional
        Number of vertices (default: the largest index + 1).
    edge_data : tuple, optional
        :func:`edges` of ``F``, when already at hand.

    Returns
    -------
    sizes : (loops,) int array

    Examples
    --------
    >>> import numpy as np
    >>> boundary_loop_sizes(np.array([[0, 1, 2], [0, 2, 3]])).tolist()
    [4]
    """
    F = np.asarray(F, dtype=np.int64)
    E, _, count = edges(F) if edge_data is None else edge_data
    Eb = E[count == 1]
    if not len(Eb):
        return np.zeros(0, np.int64)
    n = int(F.max()) + 1 if n is None else n
    lab = vertex_components(Eb, n)
    return np.sort(np.bincount(np.unique(lab[Eb[:, 0]], return_inverse=True)[1].ravel()))[::-1]


def vertex_components(E: np.ndarray, n: int) -> np.ndarray:
    """The connected component of each of ``n`` vertices through the edges ``E`` (k, 2), (n,) labels."""
    return component_labels(E[:, 0], E[:, 1], n, resolve_backend().points(n))


def face_components(F: np.ndarray, n: int, E: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each face's connected piece, numbered largest first (by faces; ties by the earliest face), and
    the faces of each piece in that order.

    Parameters
    ----------
    F : (m, 3) int array, into ``n`` vertices
    n : int
    E : (k, 2) int array, optional
        :func:`edges` of ``F``, when already at hand.

    Returns
    -------
    piece : (m,) int array, 0 for the largest piece
    sizes : (pieces,) int array

    Examples
    --------
    >>> import numpy as np
    >>> piece, sizes = face_components(np.array([[0, 1, 2], [3, 4, 5], [3, 5, 6]]), 7)
    >>> piece.tolist(), sizes.tolist()
    ([1, 0, 0], [2, 1])
    """
    F = np.asarray(F, dtype=np.int64)
    flab = vertex_components(edges(F)[0] if E is None else E, n)[F[:, 0]]
    labels, first, sizes = np.unique(flab, return_index=True, return_counts=True)
    order = np.lexsort((first, -sizes))  # largest first, then by the first face
    rank = np.empty(len(labels), np.int64)
    rank[order] = np.arange(len(labels))
    return rank[np.searchsorted(labels, flab)], sizes[order]


def first_same_face(F: np.ndarray) -> np.ndarray:
    """For each face, the earliest face on the same three vertices (itself when it is the first), (m,) int.

    Each face's indices are sorted, then the faces (lexsort: far faster than ``np.unique(axis=0)``);
    a face equal to its predecessor in that order repeats it.

    Examples
    --------
    >>> import numpy as np
    >>> first_same_face(np.array([[0, 1, 2], [1, 2, 3], [2, 0, 1]])).tolist()
    [0, 1, 0]
    """
    F = np.asarray(F)
    m = len(F)
    if not m:
        return np.zeros(0, np.int64)
    Fs = np.sort(F, axis=1)
    kernels = resolve_backend().faces(m)
    if kernels is not None:
        n = int(Fs.max()) + 1  # (three counting sorts, the last column first)
        order = stable_order(Fs[:, 2], n, kernels=kernels)
        order = stable_order(Fs[:, 0], n, stable_order(Fs[:, 1], n, order, kernels), kernels)
        first_of = np.empty(m, np.int64)
        kernels.first_of_runs(np.ascontiguousarray(Fs), order, first_of)
        return first_of
    order = np.lexsort((np.arange(m), Fs[:, 2], Fs[:, 1], Fs[:, 0]))
    same = np.all(Fs[order[1:]] == Fs[order[:-1]], axis=1)
    group_start = np.maximum.accumulate(np.where(np.concatenate([[True], ~same]), np.arange(m), 0))
    first_of = np.empty(m, np.int64)
    first_of[order] = order[group_start]
    return first_of


def half_edge_pairs(F: np.ndarray, edge_data: tuple | None = None) -> tuple[np.ndarray, ...]:
    """The two half-edges ``h1, h2`` of every edge with two faces, ``two`` those edges' rows in
    :func:`edges`, and whether the two run the same way (an orientation conflict).

    Half-edge ``3 f + c`` runs from ``F[f, c]`` to ``F[f, (c + 1) % 3]``; ``edge_data`` is
    :func:`edges` of ``F`` when already at hand.
    """
    F = np.asarray(F, dtype=np.int64)
    _, he_edge, ecount = edges(F) if edge_data is None else edge_data
    order = stable_order(he_edge, len(ecount), kernels=resolve_backend().faces(len(F)))
    starts = np.concatenate([[0], np.cumsum(ecount)[:-1]])
    two = np.flatnonzero(ecount == 2)
    h1, h2 = order[starts[two]], order[starts[two] + 1]
    src = F.ravel()
    return two, h1, h2, src[h1] == src[h2]


def corner_fans(F: np.ndarray, pairs: tuple | None = None) -> np.ndarray:
    """A fan label for every corner: corners of one vertex linked across its shared edges share a label.

    A vertex whose corners carry more than one label is pinched (its faces form several fans).

    Parameters
    ----------
    F : (m, 3) int array
    pairs : tuple, optional
        :func:`half_edge_pairs` of ``F``, when already at hand.

    Returns
    -------
    labels : (3 m,) int array, corner ``3 f + c`` is ``F[f, c]``
    """
    F = np.asarray(F, dtype=np.int64)
    m = len(F)
    two, h1, h2, same_dir = half_edge_pairs(F) if pairs is None else pairs

    def nxt(h: np.ndarray) -> np.ndarray:
        return 3 * (h // 3) + (h % 3 + 1) % 3

    a1, b1, a2, b2 = h1, nxt(h1), h2, nxt(h2)  # corners of src and dst of each half-edge
    ra, rb = np.where(same_dir, a2, b2), np.where(same_dir, b2, a2)
    return component_labels(np.concatenate([a1, b1]), np.concatenate([ra, rb]), 3 * m, resolve_backend().faces(m))


def split_fans(F: np.ndarray, n: int, pairs: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Give every fan of a vertex but its first its own copy of the vertex, numbered from ``n`` on.

    With the mesh's own :func:`half_edge_pairs` this splits pinched vertices; with pairs left
    out along a path of edges it cuts the surface along that path.

    Parameters
    ----------
    F : (m, 3) int array, into ``n`` vertices
    n : int
    pairs : tuple, optional
        :func:`half_edge_pairs` to link fans across (default: all of ``F``'s).

    Returns
    -------
    F2 : (m, 3) int array
    originals : (c,) int array, the vertex each copy ``n + i`` copies
    """
    F = np.asarray(F, dtype=np.int64)
    m = len(F)
    if not m:
        return F, np.zeros(0, np.int64)
    lab = corner_fans(F, pairs)
    key = F.ravel() * np.int64(3 * m) + lab
    uniq, inv = np.unique(key, return_inverse=True)
    vert = uniq // (3 * m)
    # the first fan of each vertex (lowest key) keeps the vertex; the others get copies
    copies = np.flatnonzero(np.concatenate([[False], vert[1:] == vert[:-1]]))
    new_index = vert.copy()
    new_index[copies] = n + np.arange(len(copies))
    return new_index[inv.ravel()].reshape(-1, 3), vert[copies]


def faces_touching(mask: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Which faces have a corner at a vertex where ``mask`` is true.

    ``mask[F].any(axis=1)`` by three gathers, quicker than numpy's reduction along so short an
    axis (the refinement's frozen retries, the polish's and the flip repair's rings call it
    several times a map).

    Parameters
    ----------
    mask : (n,) bool array
    F : (m, 3) int array

    Returns
    -------
    (m,) bool array

    Examples
    --------
    >>> import numpy as np
    >>> faces_touching(np.array([False, False, False, True]), np.array([[0, 1, 2], [1, 3, 2]])).tolist()
    [False, True]
    """
    return mask[F[:, 0]] | mask[F[:, 1]] | mask[F[:, 2]]


def edge_path_distances(V: np.ndarray, F: np.ndarray, source: int) -> np.ndarray:
    """Shortest-path distance along mesh edges from one vertex to every vertex.

    An upper bound on the geodesic distance that converges to it as the mesh is
    refined; enough to pick far-apart poles.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    source : int

    Returns
    -------
    d : (n,) float array (``inf`` for vertices not connected to ``source``)
    """
    from scipy.sparse.csgraph import dijkstra

    E, _, _ = edges(F)
    w = np.linalg.norm(np.asarray(V, dtype=float)[E[:, 0]] - np.asarray(V, dtype=float)[E[:, 1]], axis=1)
    n = len(V)
    g = sp.coo_matrix((w, (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(g, directed=False, indices=int(source))
