"""Canonical surfaces generated in code, shared by tests, examples and the demo.

Every closed surface here is genus 0 and oriented with outward normals unless its
docstring says otherwise; :func:`torus` and :func:`two_spheres` exist to be rejected.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "tetrahedron",
    "octahedron",
    "icosahedron",
    "icosphere",
    "ellipsoid",
    "bumpy_sphere",
    "torus",
    "two_spheres",
]


def tetrahedron() -> tuple[np.ndarray, np.ndarray]:
    """Regular tetrahedron inscribed in the unit sphere.

    Returns
    -------
    V : (4, 3) float array
    F : (4, 3) int array, outward

    Examples
    --------
    >>> V, F = tetrahedron()
    >>> V.shape, F.shape
    ((4, 3), (4, 3))
    """
    V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3.0)
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    return V, F


def octahedron() -> tuple[np.ndarray, np.ndarray]:
    """Regular octahedron with vertices at ``±e_x, ±e_y, ±e_z``.

    Returns
    -------
    V : (6, 3) float array
        Rows: +x, -x, +y, -y, +z, -z.
    F : (8, 3) int array, outward
    """
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return V, F


def icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """Regular icosahedron inscribed in the unit sphere.

    Returns
    -------
    V : (12, 3) float array
    F : (20, 3) int array, outward
    """
    t = (1.0 + np.sqrt(5.0)) / 2.0
    V = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
        float,
    )  # fmt: skip
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    F = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    )  # fmt: skip
    return V, F


def icosphere(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere from a subdivided icosahedron: ``10 * 4**k + 2`` vertices.

    Parameters
    ----------
    subdivisions : int
        Number of 1-to-4 splits (``5`` gives 10,242 vertices).

    Returns
    -------
    V : (n, 3) float array on the unit sphere
    F : (m, 3) int array, outward

    Examples
    --------
    >>> V, F = icosphere(2)
    >>> len(V), len(F)
    (162, 320)
    """
    if subdivisions < 0:
        raise ValueError(f"subdivisions must be >= 0, got {subdivisions}")
    V, F = icosahedron()
    for _ in range(subdivisions):
        n = len(V)
        e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e[:, 0] * n + e[:, 1], return_inverse=True)
        mid = (V[uniq // n] + V[uniq % n]) / 2.0
        m = len(F)
        a, b, c = (n + inv[:m], n + inv[m : 2 * m], n + inv[2 * m :])  # midpoints of 01, 12, 20
        F = np.concatenate(
            [np.stack(x, axis=1) for x in ((F[:, 0], a, c), (F[:, 1], b, a), (F[:, 2], c, b), (a, b, c))]
        )
        V = np.concatenate([V, mid])
        V /= np.linalg.norm(V, axis=1, keepdims=True)
    return V, F


def ellipsoid(
    axes: tuple[float, float, float] = (1.0, 0.7, 0.4), subdivisions: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere scaled along the coordinate axes.

    Parameters
    ----------
    axes : tuple of 3 float
        Semi-axes along x, y, z.
    subdivisions : int

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward
    """
    V, F = icosphere(subdivisions)
    return V * np.asarray(axes, float), F


def bumpy_sphere(subdivisions: int = 4, amplitude: float = 0.25, frequency: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A sphere with smooth radial bumps and dents, like the paper's Figure 1 surface.

    The radius is ``1 + amplitude * sin(f x) sin(f y) sin(f z)`` (a star-shaped
    surface with concave and convex regions).

    Parameters
    ----------
    subdivisions : int
        Icosphere level (``4`` gives 2,562 vertices).
    amplitude : float
        Bump height relative to the radius; below 1 keeps the surface embedded.
    frequency : int

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward
    """
    if not 0 <= amplitude < 1:
        raise ValueError(f"amplitude must be in [0, 1), got {amplitude}")
    U, F = icosphere(subdivisions)
    f = float(frequency)
    r = 1.0 + amplitude * np.sin(f * U[:, 0]) * np.sin(f * U[:, 1]) * np.sin(f * U[:, 2])
    return U * r[:, None], F


def torus(R: float = 1.0, r: float = 0.35, n_major: int = 24, n_minor: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A genus-1 torus (invalid for a sphere map; for tests and examples of errors).

    Returns
    -------
    V : (n_major * n_minor, 3) float array
    F : (2 * n_major * n_minor, 3) int array, outward
    """
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    u, v = 2 * np.pi * i / n_major, 2 * np.pi * j / n_minor
    V = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)], -1).reshape(-1, 3)

    def idx(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return (a % n_major) * n_minor + (b % n_minor)

    a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return V, F


def two_spheres(subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Two disjoint icospheres in one mesh (invalid: two components).

    Returns
    -------
    V : (2n, 3) float array
    F : (2m, 3) int array, outward
    """
    V, F = icosphere(subdivisions)
    return np.concatenate([V, V + [3.0, 0, 0]]), np.concatenate([F, F + len(V)])
