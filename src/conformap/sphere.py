"""The conformal map of a closed genus-0 surface onto the unit sphere (paper section 3).

Steps, each a function here: the puncture right-hand side ``a - ib`` of section 3.2
(:func:`puncture_rhs`), the two solves of section 3.3 (:mod:`conformap.solve`),
the inverse stereographic projection of section 3.4 (:func:`inverse_stereographic`)
and spherical coordinates (:func:`spherical_coordinates`). :class:`SphereMapper`
keeps the factorised matrix so several punctures cost one factorisation;
:func:`sphere_map` is the one-call form.

Two things differ from the paper taken literally:

* **Orientation.** With ``z = x + iy`` from ``Dx = a``, ``Dy = -b`` the map
  ``w -> z`` is holomorphic, but the projection ``(2x, 2y, r^2 - 1) / (1 + r^2)``
  reverses orientation (at the south pole it sends the plane's ``x, y`` frame to
  an inward-facing one), so the composite has degree -1 and textures come out
  mirrored. conformap uses the conjugate ``z = x - iy``, which gives degree +1.
* **Translation and scale.** The planar solution is fixed only up to
  ``z -> s (z - c)``. conformap takes ``c`` as the area-weighted mean of ``z``
  and ``s`` so that the area-weighted median of ``|z - c|`` is 1: half of the
  surface's area lands in each hemisphere. For a round sphere both choices are
  those of the exact stereographic projection, so the map is then a rotation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._numeric import fixed_sample, weighted_median
from .distortion import angle_distortion, corner_angles, distortion_summary, flipped_faces, log_area_ratio
from .geodesic import HeatGeodesics
from .laplacian import cotangent_laplacian
from .mesh import MeshReport, check_mesh, face_areas, shape_quality, vertex_areas
from .mobius import (
    best_rotation,
    log_area_objective,
    mobius_apply_sphere,
    mobius_compose,
    mobius_from_points,
    optimal_mobius,
    pole_normalization,
    sphere_to_plane,
)
from .refine import RefineInfo, RepairInfo, angle_energy, mean_error_loss, refine_angles, repair_flips
from .solve import LaplacianSolver, SolveInfo

__all__ = [
    "SphereMap",
    "SphereMapper",
    "sphere_map",
    "puncture_rhs",
    "default_puncture",
    "inverse_stereographic",
    "spherical_coordinates",
    "normalize_planar",
    "locate_on_surface",
]

METHODS = ("conformal", "paper")
NORMALIZE = ("angle", "median", "area")
#: Weight of the area term, relative to the angle loss, in the refinement after ``normalize="area"``.
AREA_TRADE = 0.1


def puncture_rhs(V: np.ndarray, F: np.ndarray, face: int) -> tuple[np.ndarray, np.ndarray]:
    """The vectors ``a`` and ``b`` of section 3.2 for a puncture in triangle ``face``.

    For the triangle ``ABC = F[face]``, ``u`` runs along ``AB`` and ``v`` towards
    ``C``; ``a_Q`` and ``b_Q`` are the ``u`` and ``v`` derivatives of the hat
    function of vertex ``Q`` on that triangle (zero off it). They do not depend on
    where in the triangle the puncture lies.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    face : int
        Index of the punctured triangle.

    Returns
    -------
    a, b : (n,) float arrays, each summing to zero

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> a, b = puncture_rhs(V, np.array([[0, 1, 2]]), 0)
    >>> a.tolist(), (b + 0.0).tolist()  # + 0.0 turns -0.0 into 0.0
    ([-1.0, 1.0, 0.0], [-1.0, 0.0, 1.0])
    """
    V = np.asarray(V, dtype=float)
    iA, iB, iC = (int(i) for i in np.asarray(F)[face])
    A, B, C = V[iA], V[iB], V[iC]
    AB = B - A
    lab = np.linalg.norm(AB)
    theta = np.dot(C - A, AB) / (lab * lab)
    E = A + theta * AB  # foot of the altitude from C
    lce = np.linalg.norm(C - E)
    a = np.zeros(len(V))
    b = np.zeros(len(V))
    # a_Q - i b_Q from the table of section 3.2.
    a[iA], b[iA] = -1.0 / lab, -(1.0 - theta) / lce
    a[iB], b[iB] = 1.0 / lab, -theta / lce
    a[iC], b[iC] = 0.0, 1.0 / lce
    return a, b


def default_puncture(V: np.ndarray, F: np.ndarray) -> int:
    """The triangle conformap punctures when none is given.

    The discrete solution is least accurate next to the puncture, where it
    approximates a pole, so the puncture goes in the largest well-shaped triangle
    whose neighbours are also well shaped: the face maximising its area times the
    smallest shape quality ``4 sqrt(3) A / (l1^2 + l2^2 + l3^2)`` over its vertices'
    one-rings. Ties go to the lowest index, so the choice is deterministic.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    face : int
    """
    F = np.asarray(F)
    q = shape_quality(V, F)
    vq = np.full(len(V), np.inf)
    np.minimum.at(vq, F.ravel(), np.repeat(q, 3))
    ring_q = vq[F].min(axis=1)
    return int(np.argmax(face_areas(V, F) * ring_q))


def inverse_stereographic(z: np.ndarray) -> np.ndarray:
    """Send points of the plane to the unit sphere (paper section 3.4).

    ``x + iy -> (2x, 2y, r^2 - 1) / (1 + r^2)``: 0 goes to the south pole, infinity
    to the north pole, the unit circle to the equator.

    Parameters
    ----------
    z : (n,) complex array

    Returns
    -------
    S : (n, 3) float array of unit vectors

    Examples
    --------
    >>> import numpy as np
    >>> inverse_stereographic(np.array([0, 1, 1j])).round(12).tolist()
    [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    """
    z = np.asarray(z, dtype=complex)
    x, y = z.real, z.imag
    r2 = x * x + y * y
    S = np.stack([2 * x, 2 * y, r2 - 1.0], axis=1) / (1.0 + r2)[:, None]
    # One more normalisation takes the radius error from a few ulps to at most one.
    return S / np.linalg.norm(S, axis=1, keepdims=True)


def spherical_coordinates(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Longitude and latitude of points on the unit sphere.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors

    Returns
    -------
    lon : (n,) float array, radians in (-pi, pi], ``atan2(y, x)``
    lat : (n,) float array, radians in [-pi/2, pi/2], ``asin(z)``; +pi/2 at the north pole
    """
    S = np.asarray(S, dtype=float)
    lon = np.arctan2(S[:, 1], S[:, 0])
    lat = np.arcsin(np.clip(S[:, 2], -1.0, 1.0))
    return lon, lat


def normalize_planar(z: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, complex, float]:
    """Translate and scale planar coordinates so half the weight lies inside the unit circle.

    Parameters
    ----------
    z : (n,) complex array
    weights : (n,) positive float array (vertex areas)

    Returns
    -------
    z_norm : (n,) complex array, ``(z - c) / s``
    c : complex, the weighted mean of ``z``
    s : float, the weighted median of ``|z - c|``
    """
    w = np.asarray(weights, dtype=float)
    c = complex(np.sum(w * z) / np.sum(w))
    s = weighted_median(np.abs(z - c), w)
    return (z - c) / s, c, s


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
    if not np.all(np.isfinite(x)):
        raise ValueError(f"north point {x.tolist()} is not finite")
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


@dataclass
class SphereMap:
    """The result of :func:`sphere_map`: a map of the input's vertices onto the unit sphere.

    Attributes
    ----------
    S : (n, 3) float array
        Image of each input vertex on the unit sphere, in the input's vertex order.
    lon, lat : (n,) float arrays
        Spherical coordinates of ``S`` in radians.
    z : (n,) complex array
        Normalised planar coordinates before the projection (``S`` is their inverse
        stereographic image; the puncture's vertices have the largest ``|z|``).
    V : (n, 3) float array
        The input vertices.
    F : (m, 3) int array
        Faces as the map used them: the input's, or the input's with each face
        reversed when the input was oriented inward.
    inward : bool
        Whether the input's faces pointed inward (and were reversed for the map).
    puncture_face : int
        Triangle of ``F`` holding the puncture, which maps to the north pole.
    puncture_point : (3,) float array
        The puncture (the triangle's centroid).
    center, scale : complex, float
        The normalisation ``z = (z_raw - center) / scale``.
    method : str
    solve : SolveInfo
        Solver, iterations, relative residuals.
    timings : dict of str to float
        Seconds per stage.
    report : MeshReport
        Validation report of the input.
    poles : (north, south, meridian) vertex indices, or None
        Set when the map was normalised to chosen poles (then ``z`` is the
        stereographic coordinate of ``S``, ``inf`` at the north pole).
    north_point : (face, (3,) barycentric array) or None
        Where the north pole sits when it was given as a surface point (then
        ``poles[0]`` is the nearest vertex of that triangle).
    normalize : str
        ``"median"`` (half the area in each hemisphere) or ``"area"`` (the Moebius
        transformation minimising the mean ``|log area ratio|``).
    steps : list of str
        What was done beyond the paper's recipe (flip repair, refinement, normalisation), in order.
    repair, refine : RepairInfo, RefineInfo or None
        Details of those steps.
    """

    S: np.ndarray
    lon: np.ndarray
    lat: np.ndarray
    z: np.ndarray
    V: np.ndarray
    F: np.ndarray
    inward: bool
    puncture_face: int
    puncture_point: np.ndarray
    center: complex
    scale: float
    method: str
    solve: SolveInfo
    timings: dict[str, float] = field(default_factory=dict)
    report: MeshReport | None = None
    poles: tuple[int, int, int] | None = None
    normalize: str = "median"
    north_point: tuple[int, np.ndarray] | None = None
    steps: list[str] = field(default_factory=list)
    repair: RepairInfo | None = None
    refine: RefineInfo | None = None

    def distortion(self) -> dict[str, float]:
        """Distortion figures of this map; see :func:`conformap.distortion.distortion_summary`."""
        return distortion_summary(self.V, self.S, self.F)

    def to_dict(self) -> dict[str, Any]:
        """Report as plain JSON-ready values (no per-vertex arrays)."""
        return {
            "vertices": int(len(self.V)),
            "faces": int(len(self.F)),
            "method": self.method,
            "orientation": "inward (faces reversed for the map)" if self.inward else "outward",
            "puncture_face": int(self.puncture_face),
            "puncture_point": [float(x) for x in self.puncture_point],
            "poles": None if self.poles is None else dict(zip(("north", "south", "meridian"), self.poles, strict=True)),
            "center": [self.center.real, self.center.imag],
            "scale": self.scale,
            "north_point": None
            if self.north_point is None
            else {"face": int(self.north_point[0]), "barycentric": [float(b) for b in self.north_point[1]]},
            "normalize": self.normalize,
            "steps": list(self.steps),
            "solver": self.solve.to_dict(),
            "timings": dict(self.timings),
        }


class SphereMapper:
    """Precompute everything a sphere map of one mesh needs; map with any puncture.

    Validation, the cotangent matrix and its factorisation happen once, in the
    constructor; each :meth:`map` then costs two triangular solves.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
        A closed, manifold, connected genus-0 triangle mesh, oriented consistently
        (inward is fine: it is detected and handled).
    solver : {"direct", "cg"}
        See :mod:`conformap.solve`.
    rtol : float, optional
        CG stopping tolerance.

    Raises
    ------
    MeshError
        The subclass naming the first problem with the mesh (see :func:`conformap.validate`).

    Examples
    --------
    >>> from conformap import gallery
    >>> mapper = SphereMapper(*gallery.icosphere(2))
    >>> m1, m2 = mapper.map(puncture=0), mapper.map(puncture=100)
    >>> m1.distortion()["flipped"], m2.distortion()["flipped"]
    (0, 0)
    """

    def __init__(self, V: Any, F: Any, *, solver: str = "direct", rtol: float | None = None):
        t0 = time.perf_counter()
        self.V, self.F_input, self.report = check_mesh(V, F)
        t1 = time.perf_counter()
        self.inward = bool(self.report.inward)
        self.F = self.F_input[:, [0, 2, 1]] if self.inward else self.F_input
        self.D = cotangent_laplacian(self.V, self.F)
        t2 = time.perf_counter()
        kw = {} if rtol is None else {"rtol": rtol}
        self.solver = LaplacianSolver(self.D, solver, **kw)
        t3 = time.perf_counter()
        self._areas = vertex_areas(self.V, self.F)
        self._geodesics: HeatGeodesics | None = None  # built on the first map with chosen poles
        self._theta0: np.ndarray | None = None  # input corner angles, for the angle gauge
        self.timings = {"validate": t1 - t0, "laplacian": t2 - t1, "factor": t3 - t2}

    def map(
        self,
        puncture: int | None = None,
        *,
        method: str = "conformal",
        normalize: str | None = None,
        north: int | None = None,
        south: int | None = None,
        meridian: int | None = None,
        north_point: Any = None,
        refine_iterations: int = 100,
        literal_orientation: bool = False,
    ) -> SphereMap:
        """Map the surface to the sphere with the puncture in triangle ``puncture``.

        Parameters
        ----------
        puncture : int, optional
            Face index; default :func:`default_puncture`.
        method : {"conformal", "paper"}
            ``"conformal"`` (default): the paper's map, then any flipped triangles
            repaired (:func:`conformap.refine.repair_flips`) and the corner-angle
            error minimised on the sphere without flipping any triangle
            (:func:`conformap.refine.refine_angles`); this removes the distortion
            next to the puncture. ``"paper"``: the paper's finite-element map alone.
        normalize : {"angle", "median", "area"}, optional
            The Moebius normalisation: ``"angle"`` (default for ``"conformal"``) the
            one with the least angle error, ``"median"`` (default for ``"paper"``)
            half the area in each hemisphere, ``"area"`` the least mean ``|log area
            ratio|`` (:func:`conformap.mobius.area_normalization`); with
            ``"conformal"`` and no poles, ``"area"`` is followed by a mean-error
            refinement with a small area term (``AREA_TRADE``), which lowers the area
            distortion further at about the same angle error (reported in ``steps``).
            With poles, only the dilation about the poles is chosen. The rotation left free is fixed by
            the paper's map, so the result depends on the surface alone.
        north, south, meridian : int, optional
            Vertex indices for the north pole, the south pole and a point of the prime
            meridian (longitude 0), applied by a Moebius transformation (paper,
            Figure 5). With ``north`` alone, ``south`` defaults to the vertex farthest
            from it in geodesic distance (heat method, :mod:`conformap.geodesic`)
            and ``meridian`` to the vertex farthest from both. Two users choosing the
            same north pole get the same coordinates.
        north_point : (3,) float array, optional
            A point on the surface (not necessarily a vertex) for the north pole,
            instead of ``north``; it lands on ``(0, 0, 1)`` (its image is the
            barycentric interpolation on its triangle, normalised). ``south`` and
            ``meridian`` default as for ``north`` from the nearest vertex.
        refine_iterations : int
            Most refinement steps of the ``"conformal"`` method.
        literal_orientation : bool
            Use the paper's ``z = x + iy`` verbatim, which mirrors the map (degree -1).
            Only for comparison with the paper; never what you want for a texture
            (only with ``method="paper"``).

        Returns
        -------
        SphereMap
        """
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        if normalize is None:
            normalize = "angle" if method == "conformal" else "median"
        if normalize not in NORMALIZE:
            raise ValueError(f"unknown normalize {normalize!r}; choose one of {', '.join(NORMALIZE)}")
        if refine_iterations < 0:
            raise ValueError(f"refine_iterations must be >= 0, got {refine_iterations}")
        if literal_orientation and method != "paper":
            raise ValueError("literal_orientation is only for method='paper'")
        m, n = len(self.F), len(self.V)
        for name, v in (("north", north), ("south", south), ("meridian", meridian)):
            if v is not None and not 0 <= int(v) < n:
                raise ValueError(f"{name} vertex {v} is out of range: the mesh has {n} vertices (0..{n - 1})")
        pole_point = None
        if north_point is not None:
            if north is not None:
                raise ValueError("give north or north_point, not both")
            pole_face, pole_bary = locate_on_surface(self.V, self.F, north_point)
            north = int(self.F[pole_face][np.argmax(pole_bary)])
            pole_point = (pole_face, pole_bary)
        if north is None and (south is not None or meridian is not None):
            raise ValueError("south and meridian need a north pole: give north too")
        if puncture is None and north is not None:
            # Puncture next to the chosen north pole: the solution's error stays at the pole.
            ring = np.flatnonzero(np.any(self.F == int(north), axis=1))
            face = int(ring[np.argmax(face_areas(self.V, self.F[ring]) * shape_quality(self.V, self.F[ring]))])
        elif puncture is None:
            face = default_puncture(self.V, self.F)
        else:
            face = int(puncture)
            if not 0 <= face < m:
                raise ValueError(f"puncture face {puncture} is out of range: the mesh has {m} faces (0..{m - 1})")
        t0 = time.perf_counter()
        a, b = puncture_rhs(self.V, self.F, face)
        s = self.solver
        s.info = SolveInfo(s.method, factor_seconds=s.info.factor_seconds)
        x = s.solve(a)
        y = s.solve(-b)  # the paper's Dy = -b, so that D z = a - ib
        t1 = time.perf_counter()
        z = x + 1j * y if literal_orientation else x - 1j * y
        z, c, scale = normalize_planar(z, self._areas)
        S = inverse_stereographic(z)
        steps: list[str] = []
        repair = refine = None
        t2 = time.perf_counter()
        t_area = 0.0
        S_paper = S
        if method == "conformal":
            S, steps, repair, refine = self._improve(S, refine_iterations)
        t3 = time.perf_counter()
        if north is not None:
            north = int(north)
            if south is None or meridian is None:
                if self._geodesics is None:
                    self._geodesics = HeatGeodesics(self.V, self.F, D=self.D, solver=self.solver)
                dn = self._geodesics.distances(north if pole_point is None else pole_point)
                south = int(np.argmax(dn)) if south is None else int(south)
                if meridian is None:
                    ds = self._geodesics.distances(south)
                    score = np.minimum(dn, ds)
                    score[[north, south]] = -1.0
                    meridian = int(np.argmax(score))
            if pole_point is None:
                M = pole_normalization(S, north, int(south), int(meridian), self._areas)
                steps.append(f"poles: north {north}, south {south}, meridian {meridian} (Moebius)")
            else:
                # The point's image (barycentric on its chord triangle) as one more row, with no
                # weight in the area balance; a Moebius map is not affine on the triangle, so
                # repeat until the interpolated point itself sits on the pole (quadratic).
                p = pole_point[1] @ S[self.F[pole_point[0]]]
                S_ext = np.vstack([S, p / np.linalg.norm(p)])
                M = pole_normalization(S_ext, n, int(south), int(meridian), np.append(self._areas, 0.0))
                M = self._pin(S, pole_point, int(south), int(meridian), M)
                steps.append(
                    f"poles: north point in face {pole_point[0]} (barycentric "
                    f"{np.round(pole_point[1], 6).tolist()}), south {south}, meridian {meridian} (Moebius)"
                )
            S = mobius_apply_sphere(M, S)
            if normalize != "median":
                objective = self._angle_objective() if normalize == "angle" else self._area_objective()
                M, before, after = optimal_mobius(S, objective, fix_poles=True)
                if pole_point is not None:
                    M = self._pin(S, pole_point, int(south), int(meridian), M)
                S = mobius_apply_sphere(M, S)
                steps.append(f"{normalize} normalisation about the poles: {before:.4g} -> {after:.4g} (dilation)")
        else:
            if method == "conformal" and normalize == "median":
                # Refinement moved the map along the (nearly free) Moebius directions: recentre.
                zz, _, _ = normalize_planar(sphere_to_plane(S), self._areas)
                S = inverse_stereographic(zz)
            elif normalize == "area" or (normalize == "angle" and method == "paper"):
                # (the conformal method already chose its angle gauge before the last refinement)
                objective = self._angle_objective() if normalize == "angle" else self._area_objective()
                M, before, after = optimal_mobius(S, objective, gradient=getattr(objective, "gradient", None))
                S = mobius_apply_sphere(M, S)
                label = "angle energy" if normalize == "angle" else "mean |log area ratio|"
                steps.append(f"{normalize} normalisation: {label} {before:.4g} -> {after:.4g} (Moebius)")
                if normalize == "area" and method == "conformal" and refine_iterations:
                    ta = time.perf_counter()
                    S = self._area_refine(S, refine_iterations, steps)
                    t_area = time.perf_counter() - ta
            if method == "conformal" or normalize != "median":
                # Only a rotation is left free: take the one closest to the paper's map.
                S = S @ best_rotation(S, S_paper, self._areas).T
        if method == "conformal":
            S = self._repair_after_normalisation(S, steps)
        if S is not S_paper:  # moved after the projection: z follows S
            z = sphere_to_plane(S)
        lon, lat = spherical_coordinates(S)
        t4 = time.perf_counter()
        # (the area refinement counts as refinement, so "normalize" is the Moebius search alone)
        timings = dict(
            self.timings, solve=t1 - t0, refine=t3 - t2 + t_area, normalize=t4 - t3 - t_area, project=t2 - t1
        )
        timings["total"] = sum(timings.values())
        return SphereMap(
            S=S,
            lon=lon,
            lat=lat,
            z=z,
            V=self.V,
            F=self.F,
            inward=self.inward,
            puncture_face=face,
            puncture_point=self.V[self.F[face]].mean(axis=0),
            center=c,
            scale=scale,
            method=method,
            solve=s.info,
            timings=timings,
            report=self.report,
            poles=None if north is None else (north, int(south), int(meridian)),
            north_point=None if pole_point is None else (pole_point[0], pole_point[1]),
            normalize=normalize,
            steps=steps,
            repair=repair,
            refine=refine,
        )

    def _improve(self, S: np.ndarray, iterations: int):
        """Repair flips, then refine angles; the steps are reported, never silent."""
        steps: list[str] = []
        repair = None
        if flipped_faces(S, self.F).size:
            S, repair = repair_flips(self.V, self.F, S)
            steps.append(
                f"flip repair: {repair.flipped_before} -> {repair.flipped_after} flipped triangles "
                f"({repair.patch_vertices} vertices re-solved, {repair.rings} rings)"
            )
        if repair is not None and repair.flipped_after:
            steps.append("refinement skipped: the map still has flipped triangles")
            return S, steps, repair, None
        S, refine = refine_angles(self.V, self.F, S, iterations=iterations)
        steps.append(
            f"angle refinement: {refine.iterations} steps, energy {refine.energy_start:.4g} -> "
            f"{refine.energy_end:.4g} ({refine.stopped})"
        )
        # The chord triangles' angles depend on the Moebius gauge (much on coarse meshes):
        # choose the best one, then refine again from there.
        objective = self._angle_objective()
        M, before, after = optimal_mobius(S, objective, gradient=objective.gradient)
        T = mobius_apply_sphere(M, S) if after < before else S
        if after < before and flipped_faces(T, self.F).size == 0:  # (the energy saw a sample of faces)
            S = T
            if iterations == 0:
                steps.append(f"angle gauge: energy {before:.4g} -> {after:.4g} (Moebius)")
            else:
                S, again = refine_angles(self.V, self.F, S, iterations=max(1, iterations // 2))
                steps.append(
                    f"angle gauge: energy {before:.4g} -> {after:.4g} (Moebius); refinement: "
                    f"{again.iterations} steps, energy -> {again.energy_end:.4g} ({again.stopped})"
                )
                refine = _chain(refine, again)
        if iterations:
            # Last, the mean error itself (a smoothed |e|, quartic guard on the worst corners):
            # the energy above spends effort on large errors that the mean weighs less.
            # Measured: 4-10% lower mean on the shared meshes, the worst corner about unchanged.
            T, again, mean_before = self._mean_error_refine(S, iterations)
            mean_after = float(angle_distortion(self.V, T, self.F).mean())
            kept = mean_after < mean_before
            steps.append(
                f"mean-error refinement: {again.iterations} steps, mean angle error "
                f"{mean_before:.4g} -> {mean_after:.4g} deg ({again.stopped})" + ("" if kept else "; not kept")
            )
            if kept:  # (energies stay those of angle_energy's default loss, comparable with the start)
                S = T
                again.energy_end = angle_energy(S, self.F, self._theta0)[0]
                refine = _chain(refine, again)
        return S, steps, repair, refine

    def _mean_error_refine(self, S: np.ndarray, iterations: int, area_trade: float = 0.0):
        """:func:`conformap.refine.refine_angles` with :func:`~conformap.refine.mean_error_loss` from ``S``.

        The loss is scaled by twice the RMS corner error of ``S`` (so the preconditioner's step
        size holds), the area term by ``area_trade`` times that. Returns the refined points,
        the RefineInfo and the mean angle error of ``S`` in degrees.
        """
        err = corner_angles(S, self.F) - self._theta0
        scale = 2.0 * float(np.sqrt(np.mean(err**2)))
        loss = mean_error_loss(scale)
        T, info = refine_angles(self.V, self.F, S, iterations=iterations, loss=loss, area_weight=area_trade * scale)
        return T, info, float(np.degrees(np.abs(err).mean()))

    def _repair_after_normalisation(self, S: np.ndarray, steps: list[str]) -> np.ndarray:
        """Untangle triangles folded by a Moebius map, saying so.

        A Moebius map keeps the map conformal but, in crowded regions, rounding can fold a
        tiny triangle: it is repaired locally (the poles, far from it, stay where they are).
        """
        if not flipped_faces(S, self.F).size:
            return S
        S, fix = repair_flips(self.V, self.F, S)
        steps.append(
            f"flip repair after normalisation: {fix.flipped_before} -> {fix.flipped_after} flipped triangles "
            f"({fix.patch_vertices} vertices re-solved)"
        )
        if fix.flipped_after:
            steps.append(f"WARNING: {fix.flipped_after} triangles are still flipped")
        return S

    def _area_refine(self, S: np.ndarray, iterations: int, steps: list[str]) -> np.ndarray:
        """Refine the mean angle error in the area gauge with a small area term; kept if it lowers the area term.

        The Moebius map that balances area changes the chord triangles' angles, and the
        discretised map's triangle areas scatter about the smooth conformal factor; a mean-error
        refinement with :func:`conformap.refine.log_area_energy` weighted ``AREA_TRADE``
        (relative to the angle loss) lowers both. Measured on the shared meshes: mean |log
        area ratio| 1-13% lower, mean angle error within a few percent of before.
        """
        S = self._repair_after_normalisation(S, steps)
        if flipped_faces(S, self.F).size:
            return S
        T, info, mean_before = self._mean_error_refine(S, iterations, AREA_TRADE)
        before = float(np.abs(log_area_ratio(self.V, S, self.F)).mean())
        after = float(np.abs(log_area_ratio(self.V, T, self.F)).mean())
        kept = after < before
        steps.append(
            f"area refinement: {info.iterations} steps, mean |log area ratio| {before:.4g} -> {after:.4g}, "
            f"mean angle error {mean_before:.4g} -> "
            f"{angle_distortion(self.V, T, self.F).mean():.4g} deg ({info.stopped})" + ("" if kept else "; not kept")
        )
        return T if kept else S

    def _pin(self, S: np.ndarray, pole_point: tuple, south: int, meridian: int, M: np.ndarray) -> np.ndarray:
        """Correct ``M`` until the barycentric image of the pole point sits on the north pole.

        A Moebius map is not affine on the triangle, so the interpolated point moves by
        O(h^2) off the pole; each correction sends it to infinity while keeping the south
        pole and the meridian point where they are (quadratic convergence).
        """
        for _ in range(8):
            T = mobius_apply_sphere(M, S)
            p = pole_point[1] @ T[self.F[pole_point[0]]]
            p = p / np.linalg.norm(p)
            if np.abs(p - [0.0, 0.0, 1.0]).max() < 1e-15:
                break
            z = sphere_to_plane(np.vstack([p, T[south], T[meridian]]))
            M = mobius_compose(mobius_from_points(tuple(z), (np.inf, 0, z[2])), M)
        return M

    def _angle_objective(self):
        """Angle energy of a candidate map (on a fixed sample of at most 20,000 faces), inf if any is flipped."""
        if self._theta0 is None:
            self._theta0 = corner_angles(self.V, self.F)
        F, th = self.F, self._theta0
        if len(F) > 20000:
            pick = fixed_sample(len(F), 20000)
            F, th = F[pick], th[pick]

        def objective(T: np.ndarray) -> float:
            E, _, det, _ = angle_energy(T, F, th)
            return E if np.all(det > 0) else np.inf

        def gradient(T: np.ndarray) -> np.ndarray:
            return angle_energy(T, F, th, gradient=True)[1]

        objective.gradient = gradient
        return objective

    def _area_objective(self):
        A = face_areas(self.V, self.F)
        return lambda T: log_area_objective(T, self.F, A)


def _chain(first: RefineInfo, then: RefineInfo) -> RefineInfo:
    """One RefineInfo for two refinements run one after the other."""
    return RefineInfo(
        first.iterations + then.iterations,
        first.energy_start,
        then.energy_end,
        then.stopped,
        first.seconds + then.seconds,
    )


def sphere_map(
    V: Any,
    F: Any,
    *,
    puncture: int | None = None,
    solver: str = "direct",
    method: str = "conformal",
    normalize: str | None = None,
    north: int | None = None,
    south: int | None = None,
    meridian: int | None = None,
    north_point: Any = None,
    refine_iterations: int = 100,
) -> SphereMap:
    """Conformally map a closed genus-0 triangle mesh onto the unit sphere.

    Parameters
    ----------
    V : (n, 3) float array
        Vertex positions.
    F : (m, 3) int array
        Consistently oriented triangles (outward or inward).
    puncture : int, optional
        Triangle that goes to the north pole; default :func:`default_puncture`.
    solver : {"direct", "cg"}
        Sparse factorisation reused for both solves (default) or the paper's
        conjugate gradients.
    method : {"conformal", "paper"}
        ``"conformal"`` (default): the paper's map with flips repaired and the
        angle error minimised on the sphere; ``"paper"``: the paper's map alone,
        orientation corrected (degree +1). See :meth:`SphereMapper.map`.
    normalize : {"angle", "median", "area"}, optional
        Moebius normalisation: least angle error (default for ``"conformal"``), half
        the area per hemisphere (default for ``"paper"``), or least area distortion.
    north, south, meridian : int, optional
        Vertices for the poles and the prime meridian; see :meth:`SphereMapper.map`.
    north_point : (3,) float array, optional
        A surface point for the north pole instead of a vertex.
    refine_iterations : int
        Most refinement steps of the ``"conformal"`` method (fewer: faster, less accurate).

    Returns
    -------
    SphereMap
        ``.S`` (n, 3) on the unit sphere in the input's vertex order, ``.lon``,
        ``.lat``, diagnostics and timings.

    Raises
    ------
    MeshError
        If the mesh is not a closed, manifold, connected genus-0 triangle mesh;
        the subclass names the problem.
    SolverError
        If a solve fails.

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery, sphere_map
    >>> V, F = gallery.bumpy_sphere(3)
    >>> m = sphere_map(V, F)
    >>> bool(np.allclose(np.linalg.norm(m.S, axis=1), 1.0, atol=1e-12))
    True
    >>> d = m.distortion()
    >>> round(d["degree"], 9), d["flipped"]
    (1.0, 0)
    """
    return SphereMapper(V, F, solver=solver).map(
        puncture,
        method=method,
        normalize=normalize,
        north=north,
        south=south,
        meridian=meridian,
        north_point=north_point,
        refine_iterations=refine_iterations,
    )
