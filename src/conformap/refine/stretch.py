"""Spherical stretch-energy minimisation (Yueh, Lin, Wu and Yau, J. Sci. Comput. 2019), kept bijective:
the authalic end's start, near equal areas in a few linear solves.

The stretch energy ``sum |f(t)|^2 / |t|`` over the triangles ``t`` is least, at a given total, where
every image triangle's area is in proportion to its target. Its fixed-point iteration solves a
Dirichlet problem of the stretch Laplacian, cotangent weights of the map's own triangles times
their image-over-target area ratio, in one stereographic chart at a time, the points of the
chart's disk ``|z| < RADIUS`` free, the rest held; the two charts (the two poles) take turns.
Too large a triangle gets heavy weights and shrinks, too small a one grows.

Kept bijective: the weights are clamped at :data:`WEIGHT_FLOOR` (a positive-weight harmonic map of a
disk does not fold, Tutte, Floater) and each step is halved until no triangle is flipped by the
exact orientation test; a step that cannot be made so ends the iteration. The map of the least mean
absolute log area ratio met is returned: a step can raise it (on a mesh as coarse as the cube's 12
triangles, every step does).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from conformap.backend import Backend, resolve_backend
from conformap.linalg.factor import SPDFactor, from_lower_triangle
from conformap.linalg.laplacian import LowerPattern, cotangents
from conformap.linalg.solve import solve_dirichlet
from conformap.mesh.distortion import flipped_faces
from conformap.mesh.geometry import face_areas
from conformap.mesh.projection import HALF_TURN, inverse_stereographic, sphere_to_plane

__all__ = ["StretchInfo", "stretch_to_area"]

#: The least cotangent weight of the stretch Laplacian (a negative one can fold).
WEIGHT_FLOOR = 0.1
#: A chart's free disk: its points with ``|z|`` below this (1 is the equator) move.
RADIUS = 1.2
#: Halvings of a step before the iteration ends.
HALVINGS = 20


@dataclass(frozen=True)
class StretchInfo:
    """What :func:`stretch_to_area` did: the steps to the map it returns, why it stopped
    (``"iterations"`` or ``"blocked"``) and seconds."""

    iterations: int
    stopped: str
    seconds: float


def stretch_to_area(
    F: np.ndarray,
    S: np.ndarray,
    share: np.ndarray,
    iterations: int,
    *,
    fixed: np.ndarray | None = None,
    pattern: LowerPattern | None = None,
    factor: SPDFactor | None = None,
    backend: Backend | None = None,
) -> tuple[np.ndarray, StretchInfo]:
    """Move a bijective sphere map towards triangle areas in proportion to ``share``.

    Parameters
    ----------
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array of unit vectors, no flipped triangle
    share : (m,) float array > 0
        The area each triangle should get, in proportion (the surface's areas for an authalic map).
    iterations : int
        Steps at most (each one Dirichlet solve in one chart).
    fixed : int array, optional
        Vertices that keep their place.
    pattern : LowerPattern, optional
        The mesh's Laplacian pattern, where the caller has it.
    factor : SPDFactor, optional
        A factorisation of that pattern whose CHOLMOD analysis to reuse.
    backend : Backend, optional

    Returns
    -------
    S2 : (n, 3) float array of unit vectors, no flipped triangle
    info : StretchInfo

    Examples
    --------
    >>> from conformap import gallery, sphere_map
    >>> from conformap.mesh.distortion import distortion_summary
    >>> from conformap.mesh.geometry import face_areas
    >>> V, F = gallery.bumpy_sphere(2)
    >>> m = sphere_map(V, F)
    >>> S2, info = stretch_to_area(m.F, m.S, face_areas(V, m.F), 6)
    >>> a, b = distortion_summary(V, m.S, m.F), distortion_summary(V, S2, m.F)
    >>> b["flipped"], b["log_area_mean_abs"] < 0.5 * a["log_area_mean_abs"]
    (0, True)
    """
    t0 = time.perf_counter()
    F, P = np.asarray(F), np.array(S, dtype=float)
    n = len(P)
    backend = resolve_backend() if backend is None else backend
    pattern = LowerPattern(F, n) if pattern is None else pattern
    target = np.asarray(share, dtype=float) / np.sum(share)
    if factor is None:  # (one analysis for every step's solve: a matrix of the pattern, positive definite)
        ones = pattern.lower(np.ones(F.shape), shift=1.0)
        factor = SPDFactor.from_lower(ones, "the stretch Laplacian", backend.cholesky)
    held = np.zeros(n, dtype=bool)
    if fixed is not None:
        held[np.asarray(fixed, dtype=np.int64)] = True
    stopped = "iterations"
    area = face_areas(P, F)
    best = (P, _area_error(area, target), 0)  # (the least area error met, kept: a step can raise it)
    for it in range(iterations):
        turn = HALF_TURN if it % 2 else np.eye(3)  # (the other pole's chart every other step)
        w = 0.5 * np.maximum(cotangents(P, F), WEIGHT_FLOOR) * (area / area.sum() / target)[:, None]
        L = pattern.lower(w)
        z = sphere_to_plane(P @ turn)
        out = np.flatnonzero(held | ~(np.abs(z) < RADIUS))
        if out.size == n:
            continue
        D = from_lower_triangle(L)
        z = _finite_chart(D, z, out)
        if z is None:
            continue
        u, _ = solve_dirichlet(D, out, z[out], lower=L, share=factor, backend=backend)
        moved = _guarded(F, P, u, z, turn)
        if moved is None:
            stopped = "blocked"
            break
        P, area = moved, face_areas(moved, F)
        error = _area_error(area, target)
        if error < best[1]:
            best = (P, error, it + 1)
    return best[0], StretchInfo(best[2], stopped, time.perf_counter() - t0)


def _finite_chart(D, z: np.ndarray, out: np.ndarray) -> np.ndarray | None:
    """The chart positions ``z`` with a held point at the chart's infinity (a pole held exactly
    there) put at 0 where no free point neighbours it: no free row of the Dirichlet solve sees a
    held value, and the solve gives it back, so no step moves it. None where one does (this chart
    cannot take the step)."""
    far = out[~np.isfinite(z[out])]
    if far.size == 0:
        return z
    free = np.ones(len(z), dtype=bool)
    free[out] = False
    if free[D[:, far].tocoo().row].any():
        return None
    z = z.copy()
    z[far] = 0.0
    return z


def _area_error(area: np.ndarray, target: np.ndarray) -> float:
    """Mean absolute log ratio of the triangles' shares of ``area`` to their ``target`` shares."""
    return float(np.abs(np.log(area / area.sum() / target)).mean())


def _guarded(F: np.ndarray, P: np.ndarray, u: np.ndarray, z: np.ndarray, turn: np.ndarray) -> np.ndarray | None:
    """The points moved from chart position ``z`` towards ``u``, the step halved until no triangle is
    flipped, or None."""
    free = np.flatnonzero(u != z)
    t = 1.0
    for _ in range(HALVINGS):
        Q = P.copy()
        Q[free] = inverse_stereographic(z[free] + t * (u[free] - z[free])) @ turn
        if flipped_faces(Q, F).size == 0:
            return Q
        t *= 0.5
    return None
