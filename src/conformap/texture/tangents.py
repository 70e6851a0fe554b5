"""Tangent frames as MikkTSpace defines them, for tangent-space normal maps that viewers agree on.

glTF's ``normalTexture`` is in tangent space, and where a file stores no tangents, viewers compute
them with MikkTSpace (Morten Mikkelsen's algorithm, Blender's and the glTF specification's). So a
baker must encode with the same frames. MikkTSpace, on a mesh whose vertices are distinct in
position, normal or texture coordinates (a :class:`~conformap.texture.UVMesh`'s seam copies are
distinct vertices):

1. each triangle's direction of increasing ``u`` (from its corners' positions and coordinates),
   unit, turned by the sign of its area in ``(u, v)``;
2. at each vertex, the triangles of one orientation (``uv`` turning counter-clockwise or not)
   form a group; at each of their corners that direction is projected onto the plane of the
   vertex's normal and weighted by the corner's angle (in that plane), and the sum made unit;
3. the tangent's fourth component is +1 for a group that keeps the orientation, else -1: the
   bitangent is ``w * cross(n, t)``, the direction of increasing ``v``.

This module does exactly that in numpy (MikkTSpace's further merging of groups whose frames differ
little, and its repair of triangles without an area in ``(u, v)``, have nothing to do on a map's
coordinates: the tests compare with the reference implementation, ``mikktspace`` from npm).
"""

from __future__ import annotations

import numpy as np

__all__ = ["corner_tangents"]


def _unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return np.divide(x, n, out=np.zeros_like(x), where=n > 0)


def _projected(x: np.ndarray, n: np.ndarray) -> np.ndarray:
    return _unit(x - np.sum(x * n, axis=-1, keepdims=True) * n)


def corner_tangents(V: np.ndarray, F: np.ndarray, N: np.ndarray, UV: np.ndarray) -> np.ndarray:
    """MikkTSpace's tangent at every corner of every triangle.

    Parameters
    ----------
    V : (k, 3) float array
    F : (m, 3) int array
    N : (k, 3) float array, unit vertex normals
    UV : (k, 2) float array, texture coordinates (``v`` up, as :func:`conformap.texture.sample_texture` reads)

    Returns
    -------
    T : (m, 3, 4) float array: the unit tangent of each corner and its sign ``w``

    Examples
    --------
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    >>> T = corner_tangents(V, np.array([[0, 1, 2]]), np.tile([0, 0, 1.0], (3, 1)), V[:, :2])
    >>> T[0].round(12).tolist()
    [[1.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0]]
    """
    V, F, N, UV = (np.asarray(a, dtype=float) for a in (V, F, N, UV))
    F = F.astype(np.int64)
    P, T = V[F], UV[F]
    d1, d2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    t21, t31 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    area = t21[:, 0] * t31[:, 1] - t21[:, 1] * t31[:, 0]
    keeps = area > 0
    face_t = _unit(t31[:, 1:2] * d1 - t21[:, 1:2] * d2) * np.where(keeps, 1.0, -1.0)[:, None]
    # per (vertex, orientation): the angle-weighted sum of the projected directions
    sums = np.zeros((2 * len(V), 3))
    for c in range(3):
        n = N[F[:, c]]
        e1 = _projected(P[:, (c + 2) % 3] - P[:, c], n)
        e2 = _projected(P[:, (c + 1) % 3] - P[:, c], n)
        angle = np.arccos(np.clip(np.sum(e1 * e2, axis=1), -1.0, 1.0))
        np.add.at(sums, 2 * F[:, c] + keeps, angle[:, None] * _projected(face_t, n))
    out = np.empty((len(F), 3, 4))
    for c in range(3):
        out[:, c, :3] = _unit(sums[2 * F[:, c] + keeps])
        out[:, c, 3] = np.where(keeps, 1.0, -1.0)
    return out
