"""Mean curvature of a triangle mesh from the cotangent Laplacian.

The cotangent Laplacian applied to the vertex positions is the mean-curvature normal
(Meyer, Desbrun, Schroeder and Barr 2003): ``(D V)_i / A_i = 2 H_i n_i`` with ``A_i`` the
vertex's barycentric area. The sign is the geometric one for outward faces: positive where the
surface bends away from its outside (a sphere: ``1 / r``; a brain's gyral crowns), negative in
its folds (the sulci). FreeSurfer's ``?h.curv`` uses the opposite sign.
"""

from __future__ import annotations

import numpy as np

from .geometry import vertex_areas
from .laplacian import cotangent_laplacian

__all__ = ["mean_curvature", "vertex_normals"]


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit vertex normals, the area-weighted sum of the faces' normals (outward for outward faces).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    N : (n, 3) float array of unit vectors (zero for a vertex in no face)
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])  # twice the area, outward
    N = np.stack([np.bincount(F.ravel(), np.repeat(cross[:, d], 3), len(V)) for d in range(3)], axis=1)
    norm = np.linalg.norm(N, axis=1, keepdims=True)
    return N / np.where(norm > 0, norm, 1.0)


def mean_curvature(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed mean curvature per vertex, ``(D V)_i . n_i / (2 A_i)``.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, outward oriented

    Returns
    -------
    H : (n,) float array, in inverse length units

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.icosphere(4)
    >>> H = mean_curvature(3.0 * V, F)
    >>> bool(abs(H.mean() - 1 / 3) < 1e-3 and H.std() < 1e-2)
    True
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    K = cotangent_laplacian(V, F) @ V  # the mean-curvature normal times the vertex area, x 2
    return np.einsum("ij,ij->i", K, vertex_normals(V, F)) / (2.0 * vertex_areas(V, F))
