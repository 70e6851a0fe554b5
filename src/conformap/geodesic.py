"""Geodesic distance on the surface by the heat method (Crane, Weischedel and Wardetzky 2013).

Used to pick the default south pole (the surface point farthest from the north pole)
and the meridian point. Three steps, all with the mesh's own cotangent matrix:
diffuse heat from the source for a short time ``t = h^2`` (one sparse solve of
``(M + t D) u = delta``), normalise its gradient to a unit field ``X = -grad u / |grad u|``
on each triangle, and recover the distance as the solution of ``D phi = -div X``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from .geometry import edge_vectors, vertex_areas
from .laplacian import cotangent_laplacian, cotangents
from .solve import LaplacianSolver, SPDFactor, lower_triangle, scaled_plus_diagonal

__all__ = ["HeatGeodesics", "geodesic_distances"]


class HeatGeodesics:
    """Factorise once, then distances from any source cost two triangular solves each.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, a connected, consistently oriented triangle mesh
    D : (n, n) sparse matrix, optional
        Its cotangent matrix, if already built.
    solver : LaplacianSolver, optional
        A factorisation of ``D`` to reuse for the Poisson step.

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> V, F = gallery.icosphere(4)
    >>> d = HeatGeodesics(V, F).distances(0)
    >>> exact = np.arccos(np.clip(V @ V[0], -1, 1))  # great-circle distance
    >>> bool(np.abs(d - exact).max() < 0.05)
    True
    """

    def __init__(self, V: Any, F: Any, *, D: sp.spmatrix | None = None, solver: LaplacianSolver | None = None):
        self.V = np.asarray(V, dtype=float)
        self.F = np.asarray(F)
        self.D = cotangent_laplacian(self.V, self.F) if D is None else D
        self.poisson = LaplacianSolver(self.D, "direct") if solver is None else solver
        h = float(np.mean(np.linalg.norm(edge_vectors(self.V, self.F), axis=2)))
        # M + h^2 D, from D's lower triangle. (Its own analysis: sharing the Poisson step's would
        # cost two refactorisations a source, as each distance takes a heat and a Poisson solve.)
        L = self.poisson.lower if self.poisson.lower is not None else lower_triangle(self.D)
        H = scaled_plus_diagonal(L, h * h, vertex_areas(self.V, self.F))
        self._heat = SPDFactor.from_lower(H, "the heat-method matrix")
        self._cot = cotangents(self.V, self.F)

    def distances(self, source: int | tuple[int, np.ndarray]) -> np.ndarray:
        """Geodesic distance from a vertex, or from a point ``(face, barycentric)``, to every vertex.

        Parameters
        ----------
        source : int or (int, (3,) float array)

        Returns
        -------
        d : (n,) float array, 0 at the source (interpolated, for a point)
        """
        V, F, n = self.V, self.F, len(self.V)
        delta = np.zeros(n)
        if isinstance(source, tuple):
            face, bary = source
            delta[F[int(face)]] = np.asarray(bary, dtype=float)
        else:
            delta[int(source)] = 1.0
        u = self._heat.solve(delta)
        # Per-face gradient: grad u = sum_k u_k (N x e_k) / (2A), e_k the edge opposite corner k.
        e = edge_vectors(V, F)  # (m, 3, 3): e[:, k] runs between the two corners other than k
        N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        double_area = np.linalg.norm(N, axis=1)
        N /= double_area[:, None]
        grad = sum(u[F[:, k], None] * np.cross(N, e[:, k]) for k in range(3)) / double_area[:, None]
        X = -grad / np.maximum(np.linalg.norm(grad, axis=1), np.finfo(float).tiny)[:, None]
        # Divergence at corner k: (cot at k+2 * (e to k+1) + cot at k+1 * (e to k+2)) . X / 2
        div = np.zeros(n)
        cot = self._cot
        for k in range(3):
            i, j, l = F[:, k], F[:, (k + 1) % 3], F[:, (k + 2) % 3]
            to_j, to_l = V[j] - V[i], V[l] - V[i]
            val = cot[:, (k + 2) % 3] * np.einsum("ij,ij->i", to_j, X) + cot[:, (k + 1) % 3] * np.einsum(
                "ij,ij->i", to_l, X
            )
            div += np.bincount(i, 0.5 * val, n)
        phi, _ = self.poisson.solve(-div)
        if isinstance(source, tuple):
            return phi - float(np.asarray(source[1], dtype=float) @ phi[F[int(source[0])]])
        return phi - phi[int(source)]


def geodesic_distances(V: Any, F: Any, source: int | tuple[int, np.ndarray]) -> np.ndarray:
    """Heat-method geodesic distance from ``source`` to every vertex; see :class:`HeatGeodesics`.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    source : int or (face, (3,) barycentric array)

    Returns
    -------
    d : (n,) float array
    """
    return HeatGeodesics(V, F).distances(source)
