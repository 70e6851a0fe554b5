"""Gauges: how a sphere map's Moebius freedom is fixed, each strategy owning the freedom it leaves.

A map to the sphere stays conformal under any Moebius transformation (six real
parameters), so every map ends by choosing one. Each gauge chooses its part and then
fixes the rotation left by :func:`orientation_fit`: each vertex's direction on the sphere
as close as a rotation can bring it to its direction from the surface's centroid, so the
sphere is oriented like the surface (a brain's superior side up and anterior in front, as
on FreeSurfer's spheres; a statue's head to the north), and a moved or rotated surface
gives the moved sphere:

* :class:`MedianGauge`: half the area in each hemisphere (translation and scale in the
  plane); leaves the rotation about the polar axis, fixed without moving the equator.
* :class:`AngleGauge`: the least angle error (three parameters); leaves a rotation.
* :class:`AreaGauge`: the least mean ``|log area ratio|`` (:func:`conformap.maps.mobius_search.area_normalization`);
  leaves a rotation.
* :class:`PoleGauge`: chosen vertices (or a surface point) at the poles and on the prime
  meridian, then the dilation about the poles by ``normalize``; leaves nothing.

:func:`gauge_for` picks one from :class:`~conformap.maps.options.MapOptions`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from conformap._exceptions import OptionError
from conformap._numeric import first_best
from conformap.maps.context import MapContext
from conformap.maps.mobius import best_rotation, mobius_apply_sphere, mobius_compose, mobius_from_points
from conformap.maps.mobius_search import area_normalization, pole_normalization
from conformap.maps.options import MapOptions
from conformap.maps.steps import Step, StepKind
from conformap.mesh.projection import inverse_stereographic, normalize_planar, sphere_to_plane

__all__ = [
    "MedianGauge",
    "AngleGauge",
    "AreaGauge",
    "PoleGauge",
    "gauge_for",
    "locate_on_surface",
    "orientation_fit",
    "south_share",
]

#: Corrections of a Moebius map until the pole point's interpolated image sits on the pole
#: (quadratic convergence: two or three are enough), and the distance that counts as on it.
PIN_ROUNDS = 8
PIN_TOL = 1e-15
NORTH = np.array([0.0, 0.0, 1.0])


def south_share(S: np.ndarray, F: np.ndarray, areas: np.ndarray) -> float:
    """Share of the input's area on faces whose image's centroid lies in the southern hemisphere.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    F : (m, 3) int array
    areas : (m,) float array, the input's face areas

    Returns
    -------
    float in [0, 1]
    """
    south = S[F].mean(axis=1)[:, 2] < 0
    return float(areas[south].sum() / areas.sum())


def _rotation_about_z(S: np.ndarray, target: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The rotation about the polar axis minimising ``sum w |S R^T - target|^2`` (keeps the equator)."""
    a = np.sum(weights * (S[:, 0] * target[:, 0] + S[:, 1] * target[:, 1]))
    b = np.sum(weights * (S[:, 0] * target[:, 1] - S[:, 1] * target[:, 0]))
    phi = np.arctan2(b, a)
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def orientation_fit(S: np.ndarray, U: np.ndarray, weights: np.ndarray, about_z: bool = False):
    """The rotation of a sphere map that best matches each vertex's direction from the surface's centroid.

    Least squares over the vertices, weighted by their areas: ``R`` minimises
    ``sum w |S R^T - U|^2`` (Kabsch; ``about_z``: among rotations about the polar axis only).

    Parameters
    ----------
    S : (n, 3) float array of unit vectors, the map
    U : (n, 3) float array of unit vectors, the directions from the centroid
    weights : (n,) float array
    about_z : bool

    Returns
    -------
    R : (3, 3) float array, apply as ``S @ R.T``
    fit : float
        The weighted mean angle in degrees between ``S R^T`` and ``U`` (0: a radial surface).

    Examples
    --------
    >>> from conformap import gallery
    >>> S, _ = gallery.icosphere(2)
    >>> c, s = np.cos(0.4), np.sin(0.4)
    >>> R0 = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    >>> R, fit = orientation_fit(S @ R0, S, np.ones(len(S)))
    >>> bool(np.allclose(R, R0)), bool(fit < 1e-4)  # (arccos near 1: about 1e-6 degrees of rounding)
    (True, True)
    """
    R = (_rotation_about_z if about_z else best_rotation)(S, U, weights)
    cosines = np.clip(np.einsum("ij,ij->i", S @ R.T, U), -1.0, 1.0)
    return R, float(np.degrees(np.arccos(cosines)) @ weights / weights.sum())


def _rotated(ctx: MapContext, S: np.ndarray, about_z: bool = False) -> tuple[np.ndarray, Step]:
    t0 = time.perf_counter()
    U, w = ctx.centroid_directions
    R, fit = orientation_fit(S, U, w, about_z)
    S = S @ R.T
    detail = {"axis": "z" if about_z else "any", "orientation_fit_deg": fit}
    return S, Step(StepKind.ROTATION, time.perf_counter() - t0, detail=detail, timing="normalize")


@dataclass(frozen=True)
class MedianGauge:
    """Half the area in each hemisphere: the plane's translation and scale
    (:func:`conformap.mesh.projection.normalize_planar`).

    The projection already chose it for the paper's map; after a refinement (which moves
    the map along the nearly free Moebius directions) it is chosen again. The rotation
    about the polar axis it leaves is fixed by :func:`orientation_fit`.
    """

    #: How the progress lines name it, and whether the map's angle gauge may orient the map instead.
    name: ClassVar[str] = "median"
    orients: ClassVar[bool] = False

    def apply(self, ctx: MapContext, S: np.ndarray, paper: np.ndarray) -> tuple[np.ndarray, list[Step]]:
        if S is paper:
            return S, []
        t0 = time.perf_counter()
        before = south_share(S, ctx.F, ctx.face_areas)
        z, _, _ = normalize_planar(sphere_to_plane(S), ctx.vertex_areas)
        S = inverse_stereographic(z)
        S, rot = _rotated(ctx, S, about_z=True)
        figures = ({"south_share": before}, {"south_share": south_share(S, ctx.F, ctx.face_areas)})
        return S, [Step(StepKind.MEDIAN_NORMALISATION, time.perf_counter() - t0, *figures, timing="normalize"), rot]


@dataclass(frozen=True)
class AngleGauge:
    """The Moebius map with the least angle error; the rotation it leaves is fixed by :func:`orientation_fit`.

    ``search=False`` when the conformal method's :func:`~conformap.maps.stages.angle_gauge_stage`
    already chose it (before its last refinements).
    """

    search: bool = True
    name: ClassVar[str] = "angle"
    orients: ClassVar[bool] = True  # (no poles: the orientation is the gauge's to choose)

    def apply(self, ctx: MapContext, S: np.ndarray, paper: np.ndarray) -> tuple[np.ndarray, list[Step]]:
        steps = []
        if self.search:
            t0 = time.perf_counter()
            M, before, after = ctx.angle_mobius(S)
            S = mobius_apply_sphere(M, S)
            steps.append(
                Step(
                    StepKind.ANGLE_NORMALISATION,
                    time.perf_counter() - t0,
                    {"energy": before},
                    {"energy": after},
                    timing="normalize",
                )
            )
        S, rot = _rotated(ctx, S)
        return S, [*steps, rot]


@dataclass(frozen=True)
class AreaGauge:
    """The Moebius map with the least mean ``|log area ratio|``; the rotation left is fixed by
    :func:`orientation_fit`. (The map's pipeline refines the mean angle error with an area term
    after it: :func:`~conformap.maps.stages.area_refine_stage`.)"""

    name: ClassVar[str] = "area"
    orients: ClassVar[bool] = False

    def apply(self, ctx: MapContext, S: np.ndarray, paper: np.ndarray) -> tuple[np.ndarray, list[Step]]:
        t0 = time.perf_counter()
        M, before, after = area_normalization(S, ctx.F, ctx.face_areas)
        S = mobius_apply_sphere(M, S)
        figures = ({"log_area_mean_abs": before}, {"log_area_mean_abs": after})
        step = Step(StepKind.AREA_NORMALISATION, time.perf_counter() - t0, *figures, timing="normalize")
        S, rot = _rotated(ctx, S)
        return S, [step, rot]


@dataclass(frozen=True)
class PoleGauge:
    """Chosen poles: ``north`` to ``(0, 0, 1)``, ``south`` to ``(0, 0, -1)``, ``meridian`` to longitude 0.

    ``north`` is a vertex, or with ``point = (face, barycentric)`` (``face`` a row of the
    context's faces, the vertices numbered as the context's; the report names the input's
    numbers of them all) the vertex of that
    triangle nearest to the surface point, whose interpolated image is then pinned exactly
    on the pole. ``south`` defaults to the vertex farthest from the north pole in geodesic
    distance (:mod:`conformap.linalg.geodesic`), ``meridian`` to the one farthest from both (ties,
    to rounding, to the lowest input number: :func:`conformap._numeric.first_best`).
    Three points fix the map up to the dilation about the poles, chosen by ``dilation``:
    ``"median"`` half the area per hemisphere, ``"angle"`` or ``"area"`` the least error.
    Nothing is left free.
    """

    north: int
    south: int | None = None
    meridian: int | None = None
    point: tuple[int, np.ndarray] | None = None
    dilation: str = "median"
    name: ClassVar[str] = "pole"
    orients: ClassVar[bool] = False
    #: Seconds that :meth:`resolved` spent finding the defaults (the poles' step reports them).
    resolved_in: float = 0.0

    def resolved(self, ctx: MapContext) -> PoleGauge:
        """This gauge with its south pole and meridian chosen (:meth:`resolve`), for a map to find its
        default poles early: their distances' Poisson solves use the map's own factorisation,
        which the puncture correction and the refinement refactorise in turn (its analysis is
        theirs too), so found before them they cost no refactorisation (the 151k brain: 0.1 s)."""
        if self.south is not None and self.meridian is not None:
            return self
        t0 = time.perf_counter()
        south, meridian = self.resolve(ctx)
        return replace(self, south=south, meridian=meridian, resolved_in=time.perf_counter() - t0)

    def resolve(self, ctx: MapContext) -> tuple[int, int]:
        """The south pole and meridian vertices, defaults by geodesic distance."""
        south, meridian = self.south, self.meridian
        if south is None or meridian is None:
            geodesics = ctx.geodesics()
            dn = geodesics.distances(self.north if self.point is None else self.point)
            south = first_best(dn, ctx.vertex_order) if south is None else south
            if meridian is None:
                score = np.minimum(dn, geodesics.distances(south))
                score[[self.north, south]] = -1.0
                meridian = first_best(score, ctx.vertex_order)
        if len({self.north, south, meridian}) < 3:
            shown = [ctx.input_vertex(v) for v in (self.north, south, meridian)]
            raise OptionError(
                f"north {shown[0]}, south {shown[1]} and meridian {shown[2]} must be three different vertices "
                "(a default pole fell on a chosen one); choose them all"
            )
        return south, meridian

    def apply(self, ctx: MapContext, S: np.ndarray, paper: np.ndarray) -> tuple[np.ndarray, list[Step]]:
        t0 = time.perf_counter() - self.resolved_in
        south, meridian = self.resolve(ctx)
        # (the report names the input's vertices)
        named = (ctx.input_vertex(v) for v in (self.north, south, meridian))
        detail: dict[str, Any] = dict(zip(("north", "south", "meridian"), named, strict=True))
        if self.point is None:
            M = pole_normalization(S, self.north, south, meridian, ctx.vertex_areas)
        else:
            # The point's image (barycentric on its chord triangle) as one more row, with no
            # weight in the area balance.
            face, bary = self.point
            p = bary @ S[ctx.F[face]]
            S_ext = np.vstack([S, p / np.linalg.norm(p)])
            M = pole_normalization(S_ext, len(S), south, meridian, np.append(ctx.vertex_areas, 0.0))
            M = self._pin(ctx, S, south, meridian, M)
            shown = ctx.input_face(face)  # (``face`` is a row of ctx.F; the report names the input's face)
            detail.update(face=shown, barycentric=[float(b) for b in bary])
        S = mobius_apply_sphere(M, S)
        steps = [Step(StepKind.POLES, time.perf_counter() - t0, detail=detail, timing="normalize")]
        if self.dilation != "median":
            S, step = self._dilate(ctx, S, south, meridian)
            steps.append(step)
        return S, steps

    def _dilate(self, ctx: MapContext, S: np.ndarray, south: int, meridian: int) -> tuple[np.ndarray, Step]:
        """The dilation about the poles with the least angle or area error."""
        t0 = time.perf_counter()
        if self.dilation == "area":
            M, before, after = area_normalization(S, ctx.F, ctx.face_areas, fix_poles=True)
        else:
            M, before, after = ctx.angle_mobius(S, fix_poles=True)
        if self.point is not None:
            M = self._pin(ctx, S, south, meridian, M)
        kind = StepKind.AREA_DILATION if self.dilation == "area" else StepKind.ANGLE_DILATION
        step = Step(kind, time.perf_counter() - t0, {"value": before}, {"value": after}, timing="normalize")
        return mobius_apply_sphere(M, S), step

    def _pin(self, ctx: MapContext, S: np.ndarray, south: int, meridian: int, M: np.ndarray) -> np.ndarray:
        """Correct ``M`` until the barycentric image of the pole point sits on the north pole.

        A Moebius map is not affine on the triangle, so the interpolated point moves by
        O(h^2) off the pole; each correction sends it to infinity while keeping the south
        pole and the meridian point where they are (quadratic convergence).
        """
        face, bary = self.point
        for _ in range(PIN_ROUNDS):
            T = mobius_apply_sphere(M, S)
            p = bary @ T[ctx.F[face]]
            p = p / np.linalg.norm(p)
            if np.abs(p - NORTH).max() < PIN_TOL:
                break
            z = sphere_to_plane(np.vstack([p, T[south], T[meridian]]))
            M = mobius_compose(mobius_from_points(tuple(z), (np.inf, 0, z[2])), M)
        return M


def locate_on_surface(V: np.ndarray, F: np.ndarray, point: Any) -> tuple[int, np.ndarray]:
    """The triangle and barycentric coordinates of the surface point nearest to ``point``.

    Searches the triangles around the nearest vertex (enough for a point on or near
    the surface), projecting onto each and clamping to the triangle.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    point : (3,) float array

    Returns
    -------
    face : int
    bary : (3,) float array, non-negative, summing to 1

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.octahedron()
    >>> face, bary = locate_on_surface(V, F, V[F[2]].mean(axis=0))
    >>> face, bary.round(6).tolist()
    (2, [0.333333, 0.333333, 0.333333])
    """
    x = np.asarray(point, dtype=float).reshape(3)
    v = int(np.argmin(np.linalg.norm(V - x, axis=1)))
    best = (np.inf, -1, None)
    for f in np.flatnonzero(np.any(F == v, axis=1)):
        a, b, c = V[F[f]]
        T = np.stack([b - a, c - a], axis=1)
        uv, *_ = np.linalg.lstsq(T, x - a, rcond=None)
        bary = np.clip(np.array([1.0 - uv.sum(), uv[0], uv[1]]), 0.0, None)
        bary /= bary.sum()
        dist = float(np.linalg.norm(bary @ V[F[f]] - x))
        if dist < best[0]:
            best = (dist, int(f), bary)
    return best[1], best[2]


def gauge_for(options: MapOptions, north: int | None, point: tuple[int, np.ndarray] | None):
    """The gauge a map with these options uses.

    Parameters
    ----------
    options : MapOptions
    north : int or None
        The north pole vertex (resolved from ``north_point`` when that was given).
    point : (face, barycentric) or None
        The north pole as a surface point.

    Returns
    -------
    MedianGauge, AngleGauge, AreaGauge or PoleGauge
    """
    if north is not None:
        return PoleGauge(north, options.south, options.meridian, point, options.normalize)
    if options.normalize == "median":
        return MedianGauge()
    if options.normalize == "angle":
        return AngleGauge(search=options.method != "conformal")
    return AreaGauge()
