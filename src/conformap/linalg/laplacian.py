"""The cotangent matrix ``D`` of the paper (section 3.2, equations 5 and 6)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from conformap.backend import resolve_backend
from conformap.mesh.checks import check_arrays
from conformap.mesh.geometry import corner_products, vertex_areas, vertex_normals
from conformap.mesh.topology import distinct_pairs

__all__ = ["cotangents", "cotangent_laplacian", "edge_weight_laplacian", "mean_curvature"]


def cotangents(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Cotangent of every corner angle.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    C : (m, 3) float array
        ``C[f, k]`` is the cotangent of the angle at corner ``F[f, k]``, which is
        opposite the edge ``F[f, k+1] - F[f, k+2]``.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> np.round(cotangents(V, np.array([[0, 1, 2]])), 12).tolist()
    [[0.0, 1.0, 1.0]]
    """
    dot, cross = corner_products(V, F)
    return dot / cross  # cos / sin: exact for any angle, no arccos


def cotangent_laplacian(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """The paper's stiffness matrix ``D_PQ = integral of grad(phi_P) . grad(phi_Q)``.

    Off the diagonal ``D_PQ = -(cot R + cot S) / 2`` for the angles ``R`` and ``S``
    opposite edge ``PQ`` (eq. 5); the diagonal makes every row sum to zero (eq. 6).
    ``D`` is symmetric positive semi-definite with the constants as its kernel on a
    connected mesh.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    D : (n, n) scipy.sparse.csr_matrix

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> V, F = gallery.octahedron()
    >>> D = cotangent_laplacian(V, F)
    >>> bool(np.allclose(D.toarray()[0], np.array([4, 0, -1, -1, -1, -1]) / np.sqrt(3)))
    True
    """
    V, F = check_arrays(V, F)  # (shapes and indices: the compiled kernels trust both)
    return edge_weight_laplacian(F, 0.5 * cotangents(V, F), len(V))


def edge_weight_laplacian(F: np.ndarray, w: np.ndarray, n: int) -> sp.csr_matrix:
    """The Laplacian ``sum w (x_i - x_j)^2`` with weight ``w[f, k]`` on the edge opposite corner ``k`` of face ``f``.

    Off the diagonal ``-(sum of the weights of edge ij over its faces)``; rows sum to zero.
    :func:`cotangent_laplacian` is the case ``w = cot / 2``; other weights (clamped,
    scaled) serve the flip repair and the refinement's preconditioner.

    Parameters
    ----------
    F : (m, 3) int array
    w : (m, 3) float array
    n : int, number of vertices

    Returns
    -------
    L : (n, n) scipy.sparse.csr_matrix, symmetric
    """
    i, j = _edge_ends(F)
    W = sp.coo_matrix((np.asarray(w, dtype=float).T.ravel(), (i, j)), shape=(n, n)).tocsr()
    W = W + W.T
    L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
    L.sum_duplicates()
    return L


def _edge_ends(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ends of the faces' edges in ``w.T.ravel()``'s order (the edge opposite corner k joins k + 1 and k + 2)."""
    return np.concatenate([F[:, 1], F[:, 2], F[:, 0]]), np.concatenate([F[:, 2], F[:, 0], F[:, 1]])


class LowerPattern:
    """The lower triangle (CSC, row >= column) of an edge-weight Laplacian's pattern, for one mesh.

    Built once, it turns new weights into the values of :func:`edge_weight_laplacian`'s lower
    triangle by two scatters, with no sparse-matrix assembly: the refinement's preconditioner is
    refactorised with new weights at every pass.

    Parameters
    ----------
    F : (m, 3) int array
    n : int, number of vertices

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> V, F = gallery.icosphere(1)
    >>> w = np.random.default_rng(0).random(F.shape)
    >>> L = LowerPattern(F, len(V)).lower(w)
    >>> K = edge_weight_laplacian(F, w, len(V))
    >>> bool(np.allclose((L + L.T - sp.diags(L.diagonal())).toarray(), K.toarray()))
    True
    """

    def __init__(self, F: np.ndarray, n: int):
        self._i, self._j = _edge_ends(np.asarray(F, dtype=np.int64))
        col, row = np.minimum(self._i, self._j), np.maximum(self._i, self._j)
        self.n = n
        kernels = resolve_backend().faces(len(F))
        if kernels is not None and bool(np.all(col < row)):
            self._sorted(col, row, kernels)
            return
        d = np.arange(n, dtype=np.int64)
        # scipy's conversion sorts by counting (a np.unique of the keys took twice as long)
        ones = np.ones(len(col) + n, dtype=np.float32)
        P = sp.csc_matrix((ones, (np.concatenate([row, d]), np.concatenate([col, d]))), shape=(n, n))
        P.sum_duplicates()  # (sorted rows in each column, no repeats)
        self.indices, self.indptr = P.indices.astype(np.int32), P.indptr.astype(np.int32)
        keys = np.repeat(d, np.diff(P.indptr)) * n + P.indices  # (ascending)
        self._edge = np.searchsorted(keys, col * n + row)
        self._diag = P.indptr[:-1].astype(np.int64)  # (row >= column: the diagonal comes first)

    def _sorted(self, col: np.ndarray, row: np.ndarray, kernels) -> None:
        """The pattern by two counting sorts of the edge entries (compiled), each column's diagonal
        first (O(entries), where a sort is O(entries log entries))."""
        n = self.n
        pairs, which, _ = distinct_pairs(col, row, n, kernels)  # (the off-diagonal entries, by column then row)
        uc, ur = pairs[:, 0], pairs[:, 1]
        per_col = np.bincount(uc, minlength=n)
        indptr = np.concatenate([[0], np.cumsum(per_col + 1)])
        first = np.cumsum(per_col) - per_col  # (each column's first entry among uc)
        slot = indptr[uc] + 1 + (np.arange(len(uc)) - first[uc])
        self._edge = slot[which]
        self._diag = indptr[:-1]
        indices = np.empty(indptr[-1], dtype=np.int32)
        indices[self._diag] = np.arange(n)
        indices[slot] = ur
        self.indices, self.indptr = indices, indptr.astype(np.int32)

    def edge_slots(self) -> np.ndarray:
        """(m, 3): where in ``indices`` each face's edge opposite corner k sits (its lower entry)."""
        return self._edge.reshape(3, -1).T

    def lower(self, w: np.ndarray, shift: float = 0.0) -> sp.csc_matrix:
        """The lower triangle of ``edge_weight_laplacian(F, w, n)``, its diagonal times ``1 + shift``."""
        w = np.asarray(w, dtype=float).T.ravel()
        data = -np.bincount(self._edge, w, len(self.indices))
        data[self._diag] = (np.bincount(self._i, w, self.n) + np.bincount(self._j, w, self.n)) * (1.0 + shift)
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))


def mean_curvature(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed mean curvature at each vertex, from the cotangent matrix (``D V = 2 H A n``).

    Positive where the surface bends away from its outward normal, like a sphere
    (``1 / r`` there); negative in folds (sulci, saddles). FreeSurfer's ``?h.curv`` has the
    opposite sign. ``A`` is the barycentric
    vertex area, so irregular vertices are off by a few per cent.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, outward

    Returns
    -------
    H : (n,) float array

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.icosphere(4)
    >>> H = mean_curvature(2.0 * V, F)
    >>> bool(np.allclose(H, 0.5, rtol=0.15)), bool(abs(np.median(H) - 0.5) < 0.01)
    (True, True)
    """
    V = np.asarray(V, dtype=float)
    F = np.asarray(F)
    N = vertex_normals(V, F)
    DV = cotangent_laplacian(V, F) @ V
    return np.einsum("ij,ij->i", DV, N) / (2.0 * vertex_areas(V, F))
