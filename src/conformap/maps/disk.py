"""Conformal maps of a disk-like surface (genus 0, one boundary loop) onto the unit disk or into the plane.

The paper's future work names surfaces with boundary; an open scan of a face or a statue is one.
:func:`disk_map` maps such a surface flip-free, in the input's vertex order:

* ``target="disk"``: the boundary on the unit circle. The start is the harmonic map with the
  boundary placed by arc length (cotangent weights; where they fold a triangle, weights clamped
  positive, which by Tutte's and Floater's theorem cannot fold a disk with a convex boundary).
  The refinement of :mod:`conformap.refine` then lowers the angle error with every triangle kept
  positive; with ``boundary="conformal"`` (default) the boundary vertices slide along the circle,
  so the boundary's placement is conformal too, and with ``"arclength"`` they stay put.
* ``target="plane"``: free boundary. Least-squares conformal maps (LSCM: the conformal energy,
  Dirichlet energy minus image area, with two boundary vertices pinned) as the start, the
  disk's start where LSCM folds a triangle, then the same refinement with every vertex free.

The refinement is the sphere map's own (:func:`conformap.refine.refine_angles` through
:func:`conformap.maps.stages.refine_stage` and :func:`~conformap.maps.stages.mean_error_stage`): a
planar map is carried as the points ``(x, y, 1)``, whose chord triangles have the plane's
angles and whose ``det(p0, p1, p2)`` is twice the signed planar area, and a
:class:`PlaneSpace` says how those points may move.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from conformap._exceptions import OptionError
from conformap._numeric import inverse_permutation
from conformap.linalg.factor import SPDFactor
from conformap.linalg.laplacian import cotangent_laplacian, edge_weight_laplacian
from conformap.linalg.solve import solve_dirichlet
from conformap.maps.context import MapContext, progress_callback
from conformap.maps.options import MapOptions, refine_schedule
from conformap.maps.stages import mean_error_stage, refine_stage
from conformap.maps.steps import Step, StepKind
from conformap.mesh.checks import check_mesh
from conformap.mesh.distortion import planar_areas, planar_summary
from conformap.mesh.geometry import face_areas, planar_orientation, unit_scale
from conformap.mesh.ordering import spatial_layout
from conformap.mesh.problems import MeshReport
from conformap.mesh.topology import boundary_loops, edges
from conformap.refine.preconditioner import WEIGHT_CAP, WEIGHT_FLOOR

__all__ = ["DiskMap", "PlaneSpace", "disk_map", "lscm", "tutte_map", "TARGETS", "BOUNDARIES"]

#: Where :func:`disk_map` maps: onto the unit disk, or into the plane with a free boundary.
TARGETS = ("disk", "plane")
#: The mean-error pass is skipped when the angle pass lowered its energy by less than this share: the
#: harmonic start of a smooth, fine disk is then already close to its best (a 77k-vertex face patch:
#: 0.5% gained, and the mean-error pass's 2.4 s changed the mean error by 1e-5 degrees).
SKIP_MEAN_GAIN = 0.01
#: Refinement steps of ``quality="fast"`` here (the sphere map's 4 rely on its worst-corner polish,
#: which the disk map does not run; see the tuning page).
DISK_FAST_STEPS = 9
#: How the disk map places its boundary on the circle.
BOUNDARIES = ("conformal", "arclength")


class PlaneSpace:
    """How a planar map's points ``(x, y, 1)`` may move in :func:`conformap.refine.refine_angles`.

    Parameters
    ----------
    boundary : (k,) int array, the boundary loop's vertices
    mode : {"circle", "fixed", "free"}
        ``"circle"``: boundary vertices slide along the unit circle, and steps leave out the
        disk's three infinitesimal Moebius motions (``iz``, ``z^2 - 1``, ``i (z^2 + 1)``, tangent
        to the circle there); ``"fixed"``: boundary vertices stay; ``"free"``: every vertex moves,
        and steps leave out the plane's similarities (``1``, ``i``, ``z``, ``iz``), which change no angle.

    Its operations are numpy's (they take a refinement's ``kernels`` and leave them).
    """

    def __init__(self, boundary: np.ndarray, mode: str):
        if mode not in ("circle", "fixed", "free"):
            raise ValueError(f"mode must be 'circle', 'fixed' or 'free', not {mode!r}")
        self.boundary, self.mode = np.asarray(boundary), mode

    def tangent(self, X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
        T = np.array(X, dtype=float)
        T[:, 2] = 0.0
        b = self.boundary
        if self.mode == "fixed":
            T[b] = 0.0
        elif self.mode == "circle":
            r = P[b, :2] / np.linalg.norm(P[b, :2], axis=1, keepdims=True)
            T[b, :2] -= np.einsum("ij,ij->i", T[b, :2], r)[:, None] * r
        return T

    def retract(self, P: np.ndarray, t: float, D: np.ndarray, kernels=None) -> np.ndarray:
        Q = P + t * D
        Q[:, 2] = 1.0
        if self.mode == "circle":
            b = self.boundary
            Q[b, :2] /= np.linalg.norm(Q[b, :2], axis=1, keepdims=True)
        return Q

    def gauge_free(self, X: np.ndarray, P: np.ndarray, kernels=None) -> np.ndarray:
        if self.mode == "fixed":
            return X
        z = P[:, 0] + 1j * P[:, 1]
        if self.mode == "circle":
            fields = [1j * z, z * z - 1.0, 1j * (z * z + 1.0)]
        else:
            fields = [np.ones_like(z), np.full_like(z, 1j), z, 1j * z]
        B = np.stack([np.concatenate([f.real, f.imag]) for f in fields], axis=1)  # (2n, k)
        x = np.concatenate([X[:, 0], X[:, 1]])
        c = np.linalg.solve(B.T @ B, B.T @ x)
        r = x - B @ c
        out = np.array(X, dtype=float)
        out[:, 0], out[:, 1] = r[: len(z)], r[len(z) :]
        return out


def lifted(w: np.ndarray) -> np.ndarray:
    """Complex points ``w`` (n,) as the refinement's points ``(x, y, 1)``, (n, 3)."""
    return np.stack([w.real, w.imag, np.ones(len(w))], axis=1)


def arclength_circle(V: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """The loop's vertices on the unit circle, counter-clockwise, spaced as their arc length on the surface."""
    seg = np.linalg.norm(V[np.roll(loop, -1)] - V[loop], axis=1)
    t = np.concatenate([[0.0], np.cumsum(seg)[:-1]]) / seg.sum()
    return np.exp(2j * np.pi * t)


def lscm(V: np.ndarray, F: np.ndarray, loop: np.ndarray, D: sp.spmatrix | None = None) -> np.ndarray:
    """Least-squares conformal map of a disk-like mesh into the plane, (n,) complex.

    Minimises the conformal energy ``E_D(u) - A(u)`` (Dirichlet energy with cotangent weights
    minus the signed image area, zero exactly for a conformal map; Levy et al. 2002, Desbrun
    et al. 2002) with the loop's first vertex pinned at 0 and its farthest loop vertex at 1.
    Faces counter-clockwise as given keep their orientation.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    loop : (k,) int array, the boundary loop in its faces' direction
    D : (n, n) sparse matrix, optional
        The cotangent matrix, when already at hand.

    Returns
    -------
    w : (n,) complex array

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> from conformap.mesh.topology import boundary_loops
    >>> V, F = gallery.disk_patch(4)  # a flat disk: LSCM is a similarity of it
    >>> w = lscm(V, F, boundary_loops(F)[0])
    >>> z = V[:, 0] + 1j * V[:, 1]
    >>> s = (w[1] - w[0]) / (z[1] - z[0])
    >>> bool(np.abs(w - w[0] - s * (z - z[0])).max() < 1e-10)
    True
    """
    n = len(V)
    D = cotangent_laplacian(V, F) if D is None else D
    nxt = np.roll(loop, -1)
    # Signed area = 1/2 sum over boundary half-edges i -> j of (x_i y_j - x_j y_i) = 1/2 x^T B y.
    B = sp.coo_matrix(
        (np.r_[np.ones(len(loop)), -np.ones(len(loop))], (np.r_[loop, nxt], np.r_[nxt, loop])), shape=(n, n)
    ).tocsr()
    M = sp.bmat([[D, -0.5 * B], [0.5 * B, D]]).tocsr()  # E_C = 1/2 [x; y]^T M [x; y]
    far = loop[int(np.argmax(np.linalg.norm(V[loop] - V[loop[0]], axis=1)))]
    pins = np.array([loop[0], far, loop[0] + n, far + n])
    values = np.array([0.0, 1.0, 0.0, 0.0])
    free = np.ones(2 * n, bool)
    free[pins] = False
    u = np.zeros(2 * n)
    u[pins] = values
    rhs = -(M[free][:, pins] @ values)
    u[free] = SPDFactor(M[free][:, free], "the least-squares conformal map's system").solve(rhs)
    return u[:n] + 1j * u[n:]


def tutte_map(V: np.ndarray, F: np.ndarray, loop: np.ndarray | None = None) -> np.ndarray:
    """Tutte's embedding: uniform edge weights, the boundary on the unit circle by arc length, (n,) complex.

    The classic flip-free disk map (every interior vertex at the mean of its neighbours) and
    the reference :func:`disk_map`'s angle error is measured against; it ignores the geometry
    of the interior.

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> from conformap.mesh.distortion import planar_areas
    >>> V, F = gallery.face_patch(8)
    >>> bool((planar_areas(tutte_map(V, F), F) > 0).all())
    True
    """
    loop = boundary_loops(F)[0] if loop is None else loop
    E = edges(F)[0]
    n = len(V)
    A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = A + A.T
    L = (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()
    return solve_dirichlet(L, loop, arclength_circle(np.asarray(V, dtype=float), loop))[0]


@dataclass
class DiskMap:
    """The result of :func:`disk_map`: the input's vertices in the plane.

    Attributes
    ----------
    w : (n,) complex array
        The map, in the input's vertex order: on the unit disk (``target="disk"``, the boundary
        on the circle), or in the plane (``"plane"``, centred at 0 and scaled to the input's area).
    V : (n, 3) float array
    F : (m, 3) int array, the input's faces (their order sets the map's orientation)
    target : str
    boundary : (k,) int array, the boundary loop (counter-clockwise in the map)
    boundary_mode : str
    steps : list of Step
    report : MeshReport
    timings : dict of str to float
    """

    w: np.ndarray
    V: np.ndarray
    F: np.ndarray
    target: str
    boundary: np.ndarray
    boundary_mode: str
    steps: list[Step] = field(default_factory=list)
    report: MeshReport | None = None
    timings: dict[str, float] = field(default_factory=dict)
    quality: str = "balanced"

    @property
    def P(self) -> np.ndarray:
        """The map as a mesh with ``z = 0``, (n, 3): what ``conformap map`` writes."""
        return np.stack([self.w.real, self.w.imag, np.zeros(len(self.w))], axis=1)

    @property
    def uv(self) -> np.ndarray:
        """Texture coordinates straight from the map, (n, 2) in [0, 1]: the disk's square, or the
        plane map's bounding box scaled evenly (aspect kept)."""
        if self.target == "disk":
            return np.stack([(self.w.real + 1.0) / 2.0, (self.w.imag + 1.0) / 2.0], axis=1)
        xy = np.stack([self.w.real, self.w.imag], axis=1)
        lo = xy.min(axis=0)
        return (xy - lo) / float((xy.max(axis=0) - lo).max())

    def distortion(self) -> dict[str, float]:
        """:func:`~conformap.mesh.distortion.planar_summary` of the map."""
        return planar_summary(self.V, self.w, self.F, self.boundary, circle=self.target == "disk")

    def to_dict(self) -> dict[str, Any]:
        """Everything but the arrays, as JSON-ready values."""
        return {
            "target": self.target,
            "boundary": self.boundary_mode,
            "boundary_vertices": int(len(self.boundary)),
            "quality": self.quality,
            "vertices": int(len(self.V)),
            "faces": int(len(self.F)),
            "steps": [s.to_dict() for s in self.steps],
            "timings": dict(self.timings),
        }


def _start_step(kind: StepKind, t0: float, **detail: Any) -> Step:
    return Step(kind, time.perf_counter() - t0, detail=detail, timing="solve")


def _flipped(w: np.ndarray, F: np.ndarray) -> int:
    """Faces a planar map folds or collapses (exact orientation <= 0)."""
    return int(np.count_nonzero(planar_orientation(w, F) <= 0))


def disk_start(ctx: MapContext, loop: np.ndarray) -> tuple[np.ndarray, list[Step]]:
    """The harmonic map onto the disk, boundary by arc length; clamped weights where cotangents fold it."""
    t0 = time.perf_counter()
    values = arclength_circle(ctx.V, loop)
    w, _ = solve_dirichlet(ctx.D, loop, values, backend=ctx.backend)
    flipped = _flipped(w, ctx.F)
    if not flipped:
        return w, [_start_step(StepKind.DISK_START, t0, flipped=0)]
    # Positive weights cannot fold a disk with a convex boundary (Tutte, Floater).
    L = edge_weight_laplacian(ctx.F, np.clip(ctx.cotangents, WEIGHT_FLOOR, WEIGHT_CAP) / 2.0, len(ctx.V))
    w, _ = solve_dirichlet(L, loop, values, backend=ctx.backend)
    after = _flipped(w, ctx.F)
    return w, [_start_step(StepKind.DISK_START, t0, flipped=after, flipped_cotangent=flipped)]


def plane_start(ctx: MapContext, loop: np.ndarray) -> tuple[np.ndarray, list[Step]]:
    """LSCM, or the disk's start where LSCM folds a triangle."""
    t0 = time.perf_counter()
    w = lscm(ctx.V, ctx.F, loop, ctx.D)
    flipped = _flipped(w, ctx.F)
    if not flipped:
        return w, [_start_step(StepKind.PLANE_START, t0, flipped=0)]
    w, steps = disk_start(ctx, loop)
    return w, [_start_step(StepKind.PLANE_START, t0, flipped_lscm=flipped), *steps]


def _refined(ctx: MapContext, P: np.ndarray, caps: dict, say) -> tuple[np.ndarray, list[Step]]:
    """The angle refinement, then the mean-error one unless the angle refinement gained less than
    :data:`SKIP_MEAN_GAIN` (the start was already close to its best)."""
    say("refine")
    P, steps = refine_stage(ctx, P, caps.get("angle", 0) + caps.get("gauge", 0))
    gain = next(
        (
            (s.before["energy"] - s.after["energy"]) / s.before["energy"]
            for s in steps
            if s.kind is StepKind.ANGLE_REFINEMENT and s.before.get("energy")
        ),
        1.0,
    )
    if caps.get("mean-error", 0) and gain < SKIP_MEAN_GAIN:
        skipped = Step(StepKind.MEAN_ERROR_SKIPPED, detail={"gain": gain, "threshold": SKIP_MEAN_GAIN})
        return P, [*steps, skipped]
    say("mean error refinement")
    P, more = mean_error_stage(ctx, P, caps.get("mean-error", 0))
    return P, [*steps, *more]


def disk_map(
    V: Any,
    F: Any,
    *,
    target: str = "disk",
    boundary: str = "conformal",
    quality: str = "balanced",
    refine_iterations: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> DiskMap:
    """Conformally map a genus-0 surface with one boundary loop onto the unit disk, or into the plane.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
        A manifold, connected, consistently oriented genus-0 mesh with one boundary loop; the
        map keeps its faces' orientation (counter-clockwise seen from the side their normals face).
    target : {"disk", "plane"}
        Boundary on the unit circle, or free (see the module's notes).
    boundary : {"conformal", "arclength"}
        ``"disk"`` only: the boundary slides along the circle during the refinement, or stays where
        arc length put it.
    quality : {"fast", "balanced", "best"}
        The refinement's budget, as for :func:`conformap.sphere_map` (but ``fast``'s
        :data:`DISK_FAST_STEPS`).
    refine_iterations : int, optional
        Most refinement steps in all instead (0: the start alone).
    progress : callable, optional
        Called with each stage's name as it starts.

    Returns
    -------
    DiskMap
        ``.w`` (n,) complex, ``.P`` (n, 3) with ``z = 0``, ``.uv``, ``.distortion()``, the steps.

    Raises
    ------
    MeshError
        If the mesh is not a manifold, connected genus-0 surface with exactly one boundary loop.
    OptionError
        For options out of range, or a closed surface (map it with :func:`conformap.sphere_map`).

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> V, F = gallery.hemisphere(3)
    >>> m = disk_map(V, F)
    >>> d = m.distortion()
    >>> d["flipped"], round(d["degree"], 9), bool(d["max_radius_error"] < 1e-12)
    (0, 1.0, True)
    """
    if target not in TARGETS:
        raise OptionError(f"target must be one of {', '.join(TARGETS)}, got {target!r}")
    if boundary not in BOUNDARIES:
        raise OptionError(f"boundary must be one of {', '.join(BOUNDARIES)}, got {boundary!r}")
    if quality == "fast" and refine_iterations is None:
        refine_iterations = DISK_FAST_STEPS
    opts = MapOptions(quality=quality, refine_iterations=refine_iterations)
    caps = refine_schedule(opts)
    say = progress_callback(progress)
    t0 = time.perf_counter()
    say("validate")
    V, F, report = check_mesh(V, F, target="disk")
    if not report.n_boundary_loops:
        raise OptionError("the surface is closed (no boundary loop): a closed surface maps to the sphere")
    loop = boundary_loops(F)[0]
    t1 = time.perf_counter()
    say("laplacian")
    Vu = unit_scale(V)
    mode = "free" if target == "plane" else ("circle" if boundary == "conformal" else "fixed")
    # (large meshes numbered without locality are worked on renumbered: see SphereMapper)
    Vc, Fc, face_order, vertex_order = spatial_layout(Vu, F)
    inner = loop if vertex_order is None else inverse_permutation(vertex_order)[loop]  # (the loop in those numbers)
    space = PlaneSpace(inner, mode)
    ctx = MapContext(
        Vc, Fc, cotangent_laplacian(Vc, Fc), None, space=space, face_order=face_order, vertex_order=vertex_order
    ).one_map(progress)
    ctx.cotangents  # noqa: B018 (computed once, shared by the start and the refinement)
    t2 = time.perf_counter()
    say(f"{target} start")
    w, steps = (plane_start if target == "plane" else disk_start)(ctx, inner)
    P = lifted(w)
    P, more = _refined(ctx, P, caps, say)
    steps += more
    w = ctx.to_input(P[:, 0] + 1j * P[:, 1])
    if target == "plane":  # centred, and as large as the input (the angles fix the shape only)
        a = face_areas(V, F)
        w = w - (a @ w[F].mean(axis=1)) / a.sum()
        w *= np.sqrt(a.sum() / (0.5 * planar_areas(w, F).sum()))
    timings = {"validate": t1 - t0, "laplacian": t2 - t1}
    for s in steps:
        key = "solve" if s.timing == "solve" else "refine"
        timings[key] = timings.get(key, 0.0) + s.seconds
    timings["total"] = time.perf_counter() - t0
    return DiskMap(
        w, V, F, target, loop, boundary if target == "disk" else "free", steps, report, timings, opts.quality
    )
