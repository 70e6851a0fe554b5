"""The cotangent matrix ``D`` of the paper (section 3.2, equations 5 and 6)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .mesh import corner_products

__all__ = ["cotangents", "cotangent_laplacian"]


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
    V = np.asarray(V, dtype=float)
    F = np.asarray(F)
    n = len(V)
    C = cotangents(V, F)
    i = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    j = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
    w = -0.5 * np.concatenate([C[:, 0], C[:, 1], C[:, 2]])
    off = sp.coo_matrix((w, (i, j)), shape=(n, n))
    off = (off + off.T).tocsr()
    diag = -np.asarray(off.sum(axis=1)).ravel()
    D = (off + sp.diags(diag)).tocsr()
    D.sum_duplicates()
    return D
