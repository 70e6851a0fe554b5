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

from conformap.linalg.factor import SPDFactor, lower_triangle, scaled_plus_diagonal
from conformap.linalg.laplacian import cotangent_laplacian, cotangents
from conformap.linalg.solve import LaplacianSolver
from conformap.mesh.geometry import opposite_edges, vertex_areas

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
    cot : (m, 3) float array, optional
        The cotangents of the corner angles, if already computed.
    areas : (n,) float array, optional
        The vertex areas (the heat step's mass matrix), if already computed.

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

    def __init__(
        self,
        V: Any,
        F: Any,
        *,
        D: sp.spmatrix | None = None,
        solver: LaplacianSolver | None = None,
        cot: np.ndarray | None = None,
        areas: np.ndarray | None = None,
    ):
        self.V = np.asarray(V, dtype=float)
        self.F = np.asarray(F)
        self.D = cotangent_laplacian(self.V, self.F) if D is None else D
        self.poisson = LaplacianSolver(self.D, "direct") if solver is None else solver
        e = opposite_edges(self.V, self.F)  # e[k]: the edge opposite corner k, along the face
        h = float(np.mean([np.linalg.norm(ek, axis=1).mean() for ek in e]))
        # M + h^2 D, from D's lower triangle. (Its own analysis: sharing the Poisson step's would
        # cost two refactorisations a source, as each distance takes a heat and a Poisson solve.)
        L = self.poisson.lower if self.poisson.lower is not None else lower_triangle(self.D)
        M = vertex_areas(self.V, self.F) if areas is None else areas
        self._heat = SPDFactor.from_lower(scaled_plus_diagonal(L, h * h, M), "the heat-method matrix")
        cot = cotangents(self.V, self.F) if cot is None else cot
        # What every source shares (computed once: each distance is then its two solves and a few
        # passes over the faces): grad u = sum_k u_k (N x e_k) / (2A) per face, and the divergence
        # at corner k, (cot_(k+2) (p_(k+1) - p_k) + cot_(k+1) (p_(k+2) - p_k)) . X / 2 = c_k . X.
        N = np.cross(e[2], -e[1])  # (p1 - p0) x (p2 - p0)
        double_area = np.linalg.norm(N, axis=1)
        N /= double_area[:, None]
        self._grad = [np.cross(N, e[k]) / double_area[:, None] for k in range(3)]
        # p_(k+1) - p_k is the edge opposite corner k + 2, p_(k+2) - p_k minus the one opposite k + 1
        self._div = [
            0.5 * (cot[:, (k + 2) % 3, None] * e[(k + 2) % 3] - cot[:, (k + 1) % 3, None] * e[(k + 1) % 3])
            for k in range(3)
        ]
        self._cols = [np.ascontiguousarray(self.F[:, k]) for k in range(3)]

    def distances(self, source: int | tuple[int, np.ndarray]) -> np.ndarray:
        """Geodesic distance from a vertex, or from a point ``(face, barycentric)``, to every vertex.

        Parameters
        ----------
        source : int or (int, (3,) float array)

        Returns
        -------
        d : (n,) float array, 0 at the source (interpolated, for a point)
        """
        F, n = self.F, len(self.V)
        delta = np.zeros(n)
        if isinstance(source, tuple):
            face, bary = source
            delta[F[int(face)]] = np.asarray(bary, dtype=float)
        else:
            delta[int(source)] = 1.0
        u = self._heat.solve(delta)
        grad = sum(np.take(u, c)[:, None] * g for c, g in zip(self._cols, self._grad, strict=True))
        X = -grad / np.maximum(np.linalg.norm(grad, axis=1), np.finfo(float).tiny)[:, None]
        div = np.zeros(n)
        for c, w in zip(self._cols, self._div, strict=True):
            div += np.bincount(c, np.einsum("ij,ij->i", w, X), n)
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
