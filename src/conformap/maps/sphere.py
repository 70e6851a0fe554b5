"""The conformal map of a closed genus-0 surface onto the unit sphere (paper section 3).

:class:`SphereMapper` checks the mesh, builds the cotangent matrix and factorises it
once; :meth:`SphereMapper.map` runs the stages of :mod:`conformap.maps.stages` and a gauge of
:mod:`conformap.maps.gauge` with one validated :class:`~conformap.maps.options.MapOptions`;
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

import contextlib
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from conformap._exceptions import OptionError, SolverError
from conformap.backend import resolve_backend
from conformap.linalg.factor import from_lower_triangle
from conformap.linalg.laplacian import LowerPattern, cotangents, edge_weight_laplacian
from conformap.linalg.solve import LaplacianSolver, SolveInfo, resolve_solver
from conformap.maps.balance import balance_stage
from conformap.maps.context import MapContext, progress_callback
from conformap.maps.gauge import AreaGauge, PoleGauge, gauge_for, locate_on_surface
from conformap.maps.options import BALANCE_STEPS, METHODS, NORMALIZE, QUALITY_MAX_PLAIN, MapOptions, refine_schedule
from conformap.maps.stages import (
    angle_gauge_stage,
    area_refine_stage,
    chain_refine_info,
    correction_stage,
    default_puncture,
    final_repair_stage,
    first_repair_info,
    mean_error_stage,
    polish_stage,
    project_stage,
    puncture_rhs,
    refine_stage,
    repair_stage,
    solve_stage,
)
from conformap.maps.steps import Step, StepKind
from conformap.mesh.checks import check_mesh
from conformap.mesh.distortion import distortion_summary
from conformap.mesh.geometry import shape_quality, unit_scale
from conformap.mesh.ordering import geometric_nested_dissection, spatial_layout
from conformap.mesh.problems import MeshReport
from conformap.mesh.projection import inverse_stereographic, sphere_to_plane, spherical_coordinates
from conformap.refine.descent import RefineInfo
from conformap.refine.flips import RepairInfo
from conformap.refine.polish import POLISH_STEPS
from conformap.refine.tradeoff import checked_density

__all__ = [
    "SphereMap",
    "SphereMapper",
    "sphere_map",
    "puncture_rhs",
    "default_puncture",
    "inverse_stereographic",
    "spherical_coordinates",
    "locate_on_surface",
    "METHODS",
    "NORMALIZE",
]

#: Meshes of at least this many vertices have their factorisations ordered by nested dissection
#: (:mod:`conformap.mesh.ordering`; one order for the map's, the correction's and the refinement's).
#: Below it CHOLMOD's own AMD order has as little fill or less, and finding ours would cost more
#: than it saves.
ORDER_MIN_VERTICES = 250_000


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline after the projection: ``run(ctx, S, **kwargs) -> (S, steps)``, named
    ``label`` on the progress lines; with ``paper``, ``run`` is also given the paper's map (a gauge
    fixes the freedom it leaves closest to it)."""

    label: str
    run: Callable[..., tuple[np.ndarray, list[Step]]]
    kwargs: dict[str, Any] = field(default_factory=dict)
    paper: bool = False

    def __call__(self, ctx, S: np.ndarray, paper: np.ndarray) -> tuple[np.ndarray, list[Step]]:
        return self.run(ctx, S, paper, **self.kwargs) if self.paper else self.run(ctx, S, **self.kwargs)


#: The ``SphereMap.timings`` entries the stages' seconds add up to.
STAGE_TIMINGS = ("solve", "project", "refine", "normalize")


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
        Stereographic coordinates of ``S`` (after the projection: the normalised planar
        solution, whose puncture vertices have the largest ``|z|``; ``inf`` at a chosen north pole).
    V : (n, 3) float array
        The input vertices.
    F : (m, 3) int array
        Faces as the map used them: the input's, or the input's with each face
        reversed when the input was oriented inward.
    inward : bool
        Whether the input's faces pointed inward (and were reversed for the map).
    puncture_face : int
        Triangle of ``F`` holding the puncture.
    puncture_point : (3,) float array
        The puncture (the triangle's centroid).
    center, scale : complex, float
        The planar normalisation ``z = (z_raw - center) / scale`` of the projection.
    method : str
    solve : SolveInfo
        The map's two solves (one entry per right-hand side): iterations, relative residuals.
    timings : dict of str to float
        Seconds per stage (validate, laplacian, factor, solve, project, refine, normalize, total).
    report : MeshReport
        Validation report of the input.
    poles : (north, south, meridian) vertex indices, or None
        Set when the map was normalised to chosen poles.
    normalize : str
        The gauge: ``"angle"``, ``"median"`` or ``"area"``.
    north_point : (face, (3,) barycentric array) or None
        Where the north pole sits when it was given as a surface point (then
        ``poles[0]`` is the nearest vertex of that triangle).
    steps : list of Step
        Every stage in order, with its figures and seconds (``conformap map`` words them as
        its ``step:`` lines).
    options : MapOptions
        The options the map ran with, defaults filled in.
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
    steps: list[Step] = field(default_factory=list)
    options: MapOptions | None = None

    @property
    def repair(self) -> RepairInfo | None:
        """The flip repair of the paper's map, when one ran."""
        return first_repair_info(self.steps)

    @property
    def refine(self) -> RefineInfo | None:
        """The conformal method's refinements taken together, when they ran."""
        return chain_refine_info(self.steps)

    def distortion(self) -> dict[str, float]:
        """Distortion figures of this map; see :func:`conformap.mesh.distortion.distortion_summary`."""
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
            "options": None if self.options is None else self.options.to_dict(),
            "steps": [s.to_dict() for s in self.steps],
            "solver": self.solve.to_dict(),
            "timings": dict(self.timings),
        }


#: How far from the surface a ``north_point`` may be, as a share of the bounding box's diagonal (the
#: nearest surface point is taken: a point typed from a viewer sits a little off the triangles).
NORTH_POINT_REACH = 0.05


class SphereMapper:
    """Precompute everything a sphere map of one mesh needs; map with any puncture and options.

    Validation, the cotangent matrix and its factorisation happen once, in the
    constructor; each :meth:`map` then costs two triangular solves and its stages.
    Large meshes whose faces are numbered without locality are worked on with their faces in
    Z-curve order and their vertices renumbered to match (``self.context``;
    :func:`conformap.mesh.ordering.spatial_layout`): every result, report line and error names the
    input's faces and vertices all the same, and the result's arrays are in the input's order.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
        A closed, manifold, connected genus-0 triangle mesh, oriented consistently
        (inward is fine: it is detected and handled).
    solver : {"auto", "direct", "cg", "amg"}
        See :mod:`conformap.linalg.solve`; ``"auto"`` (default) is resolved for this mesh by
        :func:`~conformap.linalg.solve.resolve_solver` (``self.solver.method`` holds the result).
    rtol : float, optional
        CG stopping tolerance.
    progress : callable, optional
        Called with ``"validate"``, ``"laplacian"`` and ``"factor"`` as each starts.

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

    def __init__(
        self,
        V: Any,
        F: Any,
        *,
        solver: str = "auto",
        rtol: float | None = None,
        progress: Callable[[str], None] | None = None,
    ):
        MapOptions(solver=solver)  # an unknown solver is an OptionError before any work
        say = progress_callback(progress)
        tk = time.perf_counter()
        #: What the mapper's solves and refinements run on, resolved once (:mod:`conformap.backend`;
        #: the first map on a machine builds the compiled kernels here: timings' "kernels").
        self.backend = resolve_backend()
        resolve_solver(solver, 0, self.backend)  # ... and "amg" without pyamg a MissingDependencyError
        t0 = time.perf_counter()
        say("validate")
        self.V, self.F_input, self.report = check_mesh(V, F)
        t1 = time.perf_counter()
        self.inward = bool(self.report.inward)
        self.F = self.F_input[:, [0, 2, 1]] if self.inward else self.F_input
        say("laplacian")
        Vu = unit_scale(self.V)  # the map is scale-invariant; geometry at 1e160 or 1e-100 is not
        # The map works on the mesh numbered in a cache-friendly order where its own is not one
        # (the result and every report keep the input's numbers).
        Vu, Fc, face_order, vertex_order = spatial_layout(Vu, self.F)
        cot, n = cotangents(Vu, Fc), len(Vu)
        pattern = lower = None
        solver = resolve_solver(solver, n, self.backend)
        if solver in ("direct", "amg"):  # (D from the edge pattern the factorisations share: see stages.OneMap)
            pattern = LowerPattern(Fc, n)
            lower = pattern.lower(0.5 * cot)
            self.D = from_lower_triangle(lower)
        else:
            self.D = edge_weight_laplacian(Fc, 0.5 * cot, n)
        t2 = time.perf_counter()
        say("factor")
        order = None
        if solver == "direct" and n >= ORDER_MIN_VERTICES:
            order = geometric_nested_dissection(Vu, pattern.indptr, pattern.indices)
        with _thin_triangles_named(Vu, Fc, face_order):
            kw = {} if rtol is None else {"rtol": rtol}
            self.solver = LaplacianSolver(self.D, solver, lower=lower, order=order, backend=self.backend, **kw)
        t3 = time.perf_counter()
        self.context = MapContext(
            Vu,
            Fc,
            self.D,
            self.solver,
            pattern=pattern,
            cotangents=cot,
            face_order=face_order,
            vertex_order=vertex_order,
            backend=self.backend,
        )
        self.timings = {"kernels": t0 - tk, "validate": t1 - t0, "laplacian": t2 - t1, "factor": t3 - t2}

    def map(
        self,
        puncture: int | None = None,
        *,
        options: MapOptions | None = None,
        progress: Callable[[str], None] | None = None,
        density: Any = None,
        **kw: Any,
    ) -> SphereMap:
        """Map the surface to the sphere.

        Parameters
        ----------
        puncture : int, optional
            Face index for the puncture; default :func:`~conformap.maps.stages.default_puncture`
            (with ``method="paper"``, next to the north pole when one is chosen).
        options : MapOptions, optional
            All options at once; or give them as keywords (``method``, ``normalize``,
            ``north``, ``south``, ``meridian``, ``north_point``, ``refine_iterations``,
            ``literal_orientation``; see :class:`~conformap.maps.options.MapOptions`), not both.
        progress : callable, optional
            Called with each stage's name as it starts (``"solve"``, ``"project"``,
            ``"correction"``, ``"repair"``, ...), e.g. to print progress or time the stages.
        density : (n,) float array > 0, optional
            With ``balance`` above 0: the area each part of the surface gets, in proportion to
            this per-vertex weight (more texture where it is higher); default uniform.

        Returns
        -------
        SphereMap

        Raises
        ------
        OptionError
            For options out of range for this mesh or that contradict each other.
        """
        opts = self._options(options, puncture, kw)
        if density is not None and not opts.balance:
            raise OptionError("a density says how a balance above 0 shares out the area: give balance too")
        density = None if density is None else checked_density(density, len(self.V))
        ctx = self.context.one_map(progress)
        if density is not None and ctx.vertex_order is not None:
            density = density[ctx.vertex_order]
        north, point = self._north(opts)
        # (the stages take rows of ctx.F and vertices of ctx.V)
        north, staged = ctx.context_vertex(north), opts
        if ctx.vertex_order is not None:
            # (the poles in the context's numbers, every other option as resolved: dataclasses.replace)
            poles = {k: ctx.context_vertex(getattr(opts, k)) for k in ("north", "south", "meridian")}
            staged = dataclasses.replace(opts, **poles)
        if point is not None:
            point = (ctx.context_face(point[0]), point[1])
        if opts.puncture is None:
            # The paper's map punctures next to a chosen north pole (its puncture is the pole). The
            # conformal method keeps its default puncture, whose refined map is better far more
            # often than one next to the pole and never fails where that does (a sharp tip as the
            # pole); the tuning page of the documentation has the comparison.
            near = north is not None and opts.method != "conformal"
            ring = np.flatnonzero(np.any(ctx.F == north, axis=1)) if near else None
            face = default_puncture(ctx.V, ctx.F, ring, rank=ctx.face_order)
        else:
            face = ctx.context_face(opts.puncture)
        say = progress_callback(progress)
        say("solve")
        with _thin_triangles_named(ctx.V, ctx.F, ctx.face_order):
            z, info, solved = solve_stage(ctx, face, opts.literal_orientation)
        say("project")
        S, z, c, scale, projected = project_stage(ctx, z, face)
        paper, steps = S, [solved, projected]
        gauge = gauge_for(staged, north, point)
        if isinstance(gauge, PoleGauge):  # (the default poles, found with the map's own factorisation)
            say("default poles")
            gauge = gauge.resolved(ctx)
        for stage in self.pipeline(staged, gauge, density):
            say(stage.label)
            S, more = stage(ctx, S, paper)
            steps += more
        if S is not paper:  # moved after the projection: z follows S
            z = sphere_to_plane(S)
        return self._result(opts, ctx.to_input(S), ctx.to_input(z), ctx.input_face(face), c, scale, info, steps)

    def pipeline(self, opts: MapOptions, gauge, density: np.ndarray | None = None) -> list[Stage]:
        """The stages after the projection, in order: the conformal method's repair and refinements,
        the gauge (which fixes the freedom it leaves closest to the paper's map), with
        ``normalize="area"`` a refinement of the mean angle error with an area term and the
        worst-corner polish after it (a polish before would stall it), a last repair and, with
        ``balance`` above 0, the trade of angle for area (which keeps the gauge's choice)."""
        normalise = Stage(f"{gauge.name} normalisation", gauge.apply, paper=True)
        if opts.method != "conformal":
            return [normalise]
        trade = {"balance": opts.balance, "iterations": BALANCE_STEPS[opts.quality], "gauge": gauge, "density": density}
        caps = refine_schedule(opts)
        polish = Stage("polish", polish_stage, {"iterations": POLISH_STEPS if opts.refine_iterations else 0})
        area = caps.get("area", 0) if isinstance(gauge, AreaGauge) else 0
        plain = {"iterations": caps.get("angle", 0), "max_plain": QUALITY_MAX_PLAIN.get(opts.quality)}
        return [
            Stage("correction", correction_stage),
            Stage("repair", repair_stage),
            Stage("refine", refine_stage, plain),
            Stage("angle gauge", angle_gauge_stage, {"iterations": caps.get("gauge", 0), "orient": gauge.orients}),
            Stage("mean error", mean_error_stage, {"iterations": caps.get("mean-error", 0)}),
            *([] if area else [polish]),
            normalise,
            *([Stage("area refine", area_refine_stage, {"iterations": area}), polish] if area else []),
            Stage("final repair", final_repair_stage),
            *([Stage("balance", balance_stage, trade)] if opts.balance else []),
        ]

    def _options(self, options: MapOptions | None, puncture: int | None, kw: dict[str, Any]) -> MapOptions:
        if options is None:
            opts = MapOptions(puncture=puncture, solver=self.solver.method, **kw)
        elif kw:
            raise OptionError(f"give options or keywords, not both (got options and {', '.join(sorted(kw))})")
        else:
            opts = options if puncture is None else options.replace(puncture=puncture)
            if opts.solver not in ("auto", self.solver.method):
                raise OptionError(
                    f"options ask for solver {opts.solver!r} but this mapper factorised with {self.solver.method!r}; "
                    "build a SphereMapper with that solver"
                )
        opts.check_mesh(len(self.V), len(self.F))
        return opts

    def _north(self, opts: MapOptions) -> tuple[int | None, tuple[int, np.ndarray] | None]:
        """The north pole vertex and, for ``north_point``, its face and barycentric coordinates."""
        if opts.north_point is None:
            return opts.north, None
        x = np.asarray(opts.north_point, dtype=float)
        lo, hi = self.V.min(axis=0), self.V.max(axis=0)
        size = float(np.linalg.norm(hi - lo))
        away = np.maximum(np.maximum(lo - x, x - hi), 0.0)  # (per axis, from the bounding box)
        if away.max() > NORTH_POINT_REACH * size:
            raise OptionError(
                f"north point {x.tolist()} is off the surface (farther than {NORTH_POINT_REACH:g} of its size, "
                f"{size:.4g}, from its bounding box): give a point on it"
            )
        face, bary = locate_on_surface(self.V, self.F, x)
        gap = float(np.linalg.norm(bary @ self.V[self.F[face]] - x))
        if gap > NORTH_POINT_REACH * size:
            raise OptionError(
                f"north point {x.tolist()} is {gap:.4g} from the surface, more than {NORTH_POINT_REACH:g} of its "
                f"size ({size:.4g}): give a point on it"
            )
        return int(self.F[face][np.argmax(bary)]), (face, bary)

    def _result(self, opts, S, z, face, c, scale, info, steps) -> SphereMap:
        lon, lat = spherical_coordinates(S)
        timings = dict(self.timings, **{k: sum(s.seconds for s in steps if s.timing == k) for k in STAGE_TIMINGS})
        timings["total"] = sum(timings.values())
        pole_step = next((s for s in steps if s.kind is StepKind.POLES), None)
        poles = None if pole_step is None else tuple(pole_step.detail[k] for k in ("north", "south", "meridian"))
        north_point = None
        if pole_step is not None and "face" in pole_step.detail:
            north_point = (pole_step.detail["face"], np.array(pole_step.detail["barycentric"]))
        return SphereMap(
            S=S,
            lon=lon,
            lat=lat,
            z=z,
            V=self.V,
            F=self.F,
            inward=self.inward,
            puncture_face=int(face),
            puncture_point=self.V[self.F[face]].mean(axis=0),
            center=c,
            scale=scale,
            method=opts.method,
            solve=info,
            timings=timings,
            report=self.report,
            poles=poles,
            normalize=opts.normalize,
            north_point=north_point,
            steps=steps,
            options=opts,
        )


#: Shape quality (:func:`~conformap.mesh.geometry.shape_quality`) below which a triangle is named as a
#: needle or sliver when a solve fails: its cotangent weights are then of order 1e6 or more.
THIN_QUALITY = 1e-6


@contextlib.contextmanager
def _thin_triangles_named(V: np.ndarray, F: np.ndarray, face_order: np.ndarray | None = None):
    """A failed factorisation or solve names the mesh's needles and slivers, the usual cause
    (by the input's face numbers: ``F`` is the input's, or ``F_input[face_order]``, a context's).

    (A mesh with a 1e-12 sliver passes the checks, but its cotangent weights reach 1e12 and no
    solver copes; the other solver, which the bare error suggested, fails too.)
    """
    try:
        yield
    except SolverError as exc:
        q = shape_quality(V, F)
        thin = np.flatnonzero(q < THIN_QUALITY)
        if not thin.size:
            raise
        worst = thin[np.argsort(q[thin], kind="stable")][:5]
        named = worst if face_order is None else face_order[worst]
        raise SolverError(
            f"{exc}; the mesh has {thin.size} needle or sliver triangles (shape quality below {THIN_QUALITY:g}; "
            f"the thinnest: faces {', '.join(map(str, named))}, quality {q[worst[0]]:.1e}), whose cotangent weights "
            "no solver can take: collapse or remove them (merge their nearly coincident vertices), then map again"
        ) from None


def sphere_map(V: Any, F: Any, *, options: MapOptions | None = None, **kw: Any) -> SphereMap:
    """Conformally map a closed genus-0 triangle mesh onto the unit sphere.

    Parameters
    ----------
    V : (n, 3) float array
        Vertex positions.
    F : (m, 3) int array
        Consistently oriented triangles (outward or inward).
    options : MapOptions, optional
        All options at once, or give them as keywords:
    puncture : int, optional
        Triangle that goes to the north pole; default chosen from the mesh.
    solver : {"auto", "direct", "cg", "amg"}
        Sparse factorisation reused for both solves, the paper's conjugate gradients or
        multigrid-preconditioned ones; ``"auto"`` (default) picks by the mesh and what is
        installed (:func:`~conformap.linalg.solve.resolve_solver`).
    method : {"conformal", "paper"}
        ``"conformal"`` (default): the paper's map with flips repaired and the
        angle error minimised on the sphere; ``"paper"``: the paper's map alone,
        orientation corrected (degree +1).
    normalize : {"angle", "median", "area"}, optional
        Moebius gauge (:mod:`conformap.maps.gauge`): least angle error (default for
        ``"conformal"``), half the area per hemisphere (default for ``"paper"``), or
        least area distortion (then, with ``"conformal"`` and no poles, a refinement with a
        small area term).
    north, south, meridian : int, optional
        Vertices for the poles and the prime meridian (paper, Figure 5); ``south``
        defaults to the vertex farthest from ``north`` along the surface, ``meridian`` to
        the one farthest from both.
    north_point : (3,) float array, optional
        A surface point for the north pole instead of a vertex.
    refine_iterations : int, optional
        Most refinement steps in all, ``"conformal"`` only (fewer: faster, less accurate).
    quality : {"fast", "balanced", "best"}, optional
        The refinement's preset (default ``"balanced"``; see :class:`~conformap.maps.options.MapOptions`).
    progress : callable, optional
        Called with each stage's name as it starts (``"validate"``, ..., ``"solve"``, ...).

    Returns
    -------
    SphereMap
        ``.S`` (n, 3) on the unit sphere in the input's vertex order, ``.lon``,
        ``.lat``, the steps, diagnostics and timings.

    Raises
    ------
    MeshError
        If the mesh is not a closed, manifold, connected genus-0 triangle mesh;
        the subclass names the problem.
    OptionError
        For options that are out of range or contradict each other.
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
    solver = options.solver if options is not None else kw.pop("solver", "auto")
    progress = kw.pop("progress", None)
    return SphereMapper(V, F, solver=solver, progress=progress).map(options=options, progress=progress, **kw)
