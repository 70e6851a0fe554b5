"""The stages of a sphere map, each a function of the current points that returns new ones and its :class:`Step`.

The paper's recipe is two stages: :func:`solve_stage` (the puncture's right-hand side
``a - ib`` of section 3.2 and the two solves of section 3.3) and :func:`project_stage`
(normalisation in the plane and the inverse stereographic projection of section 3.4).
The default ``"conformal"`` method then runs :func:`repair_stage`, :func:`refine_stage`,
:func:`angle_gauge_stage` and :func:`mean_error_stage`; a gauge of :mod:`conformap.maps.gauge`
fixes the Moebius freedom; :func:`final_repair_stage` untangles what rounding in a
Moebius map folded. :class:`conformap.SphereMapper` lists them; each can be timed
(``Step.seconds``) and swapped on its own.

Every stage takes a :class:`MapContext` (the mesh and what is computed once for it) and the
points ``S`` (n, 3) on the unit sphere, and returns ``(S, steps)``; nothing is changed in place."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from conformap._numeric import first_best
from conformap.linalg.solve import SolveInfo, solve_dirichlet
from conformap.maps.context import ANGLE_GAUGE_FACES, MapContext
from conformap.maps.mobius import mobius_apply_sphere
from conformap.maps.mobius_search import direction_fit_mobius
from conformap.maps.steps import Step, StepKind
from conformap.mesh.distortion import corner_angles, flipped_faces
from conformap.mesh.geometry import shape_quality
from conformap.mesh.projection import HALF_TURN, inverse_stereographic, normalize_planar, sphere_to_plane
from conformap.refine.descent import RefineInfo
from conformap.refine.energies import angle_energy, mean_error_loss
from conformap.refine.flips import RepairInfo, repair_flips
from conformap.refine.polish import POLISH_DEGREES, polish_worst

#: The puncture correction holds this share of the vertices, those farthest from the puncture,
#: where the paper's map is most accurate (and at least HOLD_MIN of them); Choi-Lam-Lui hold a
#: tenth, which leaves the map worse.
HOLD_SHARE = 0.02


HOLD_MIN = 8


#: How much higher a mean angle error the angle gauge accepts from the Moebius map towards the
#: centroid directions (the brains' orientation), relative to its own (see angle_gauge_stage).
ORIENT_MEAN_SLACK = 0.01


#: ... which is fitted on a fixed sample of at most this many vertices (a smooth least-squares fit of
#: three parameters; on all 151k of a brain it cost 2.3 s).
ORIENT_VERTICES = 10000


#: The refinement after the angle gauge runs only where the gauge changed the (sampled) angle energy
#: by more than this fraction: a gauge that barely moves the energy leaves a settled map, and the
#: mean-error pass does as well from it.
GAUGE_REFINE_CHANGE = 0.1


#: Weight of the area term, relative to the angle loss, in the refinement after ``normalize="area"``.
AREA_TRADE = 0.1


#: The mean-error loss is scaled by this times the RMS corner error (the preconditioner's step size holds).
MEAN_LOSS_SCALE = 2.0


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


def default_puncture(
    V: np.ndarray, F: np.ndarray, faces: np.ndarray | None = None, rank: np.ndarray | None = None
) -> int:
    """The triangle conformap punctures when none is given.

    The discrete solution is least accurate next to the puncture, where it
    approximates a pole, so the puncture goes in the largest well-shaped triangle
    whose neighbours are also well shaped: the face maximising its area times the
    smallest shape quality ``4 sqrt(3) A / (l1^2 + l2^2 + l3^2)`` over its vertices'
    one-rings. Ties (to a relative ``1e-9``) go to the lowest index, so the choice is
    deterministic and does not depend on rounding. With
    ``faces`` (e.g. the ring of a chosen north pole) the choice is among those, by
    area times their own shape quality.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    faces : (k,) int array, optional
    rank : (m,) int array, optional
        Each face's number in the input, where ``F`` holds the input's faces in another order
        (:attr:`MapContext.face_order`): ties then go to the lowest of these.

    Returns
    -------
    face : int
        A row of ``F``.
    """
    F = np.asarray(F)
    if faces is not None:
        q, areas = shape_quality(V, F[faces], return_areas=True)
        return int(faces[first_best(areas * q, None if rank is None else rank[faces])])
    q, areas = shape_quality(V, F, return_areas=True)  # (one pass over the edges)
    vq = np.full(len(V), np.inf)
    np.minimum.at(vq, F.ravel(), np.repeat(q, 3))
    ring_q = np.minimum(np.minimum(vq[F[:, 0]], vq[F[:, 1]]), vq[F[:, 2]])
    return int(first_best(areas * ring_q, rank))


def solve_stage(ctx: MapContext, face: int, literal: bool = False) -> tuple[np.ndarray, SolveInfo, Step]:
    """Solve ``D x = a``, ``D y = -b`` for the puncture in ``face`` (a row of ``ctx.F``); ``z = x - iy``
    (``x + iy`` if ``literal``).

    The conjugate keeps the orientation (degree +1); the paper's ``x + iy`` mirrors the map.
    """
    t0 = time.perf_counter()
    a, b = puncture_rhs(ctx.V, ctx.F, face)
    (x, y), info = ctx.solver.solve_many([a, -b])  # the paper's Dy = -b, so that D z = a - ib
    z = x + 1j * y if literal else x - 1j * y
    detail = {"face": ctx.input_face(face), "right_hand_sides": 2, "iterations": list(info.iterations)}
    return z, info, Step(StepKind.SOLVE, time.perf_counter() - t0, detail=detail, timing="solve", info=info)


def project_stage(
    ctx: MapContext, z: np.ndarray, face: int | None = None
) -> tuple[np.ndarray, np.ndarray, complex, float, Step]:
    """Normalise ``z`` (half the area inside the unit circle) and project it onto the sphere.

    The punctured ``face`` is the triangle around the north pole, so its corners belong strictly
    outside the unit circle; where the median puts one on or inside it (a tetrahedron's three
    outer corners are the median), the plane is shrunk to put the nearest at radius 2.
    Returns the points, the normalised ``z``, its centre and scale, and the step.
    """
    t0 = time.perf_counter()
    z, c, scale = normalize_planar(z, ctx.vertex_areas)
    if face is not None:
        inner = float(np.abs(z[ctx.F[face]]).min())
        if 0.0 < inner <= 1.0:
            z, scale = z * (2.0 / inner), scale * inner / 2.0
    S = inverse_stereographic(z)
    return S, z, c, scale, Step(StepKind.PROJECT, time.perf_counter() - t0, timing="project")


def correction_stage(ctx: MapContext, S: np.ndarray) -> tuple[np.ndarray, list[Step]]:
    """Remove most of the puncture's distortion by re-solving the map around it.

    The paper's map is accurate far from the puncture and distorted next to it, where
    the discrete solution approximates a pole. In a chart centred on the puncture (the
    sphere turned so the puncture is at the south pole, then projected), the
    :data:`HOLD_SHARE` of the vertices nearest the antipode keep their positions and all
    others are replaced by their harmonic extension (:func:`conformap.linalg.solve.solve_dirichlet`
    with the cotangent matrix): Choi, Lam and Lui's second step, whose Beltrami solve is
    exactly this harmonic extension for a piecewise-linear map. Kept only when it lowers
    the mean angle error; it may fold triangles, which the flip repair then untangles.
    """
    t0 = time.perf_counter()
    n = len(S)
    k = min(max(round(HOLD_SHARE * n), HOLD_MIN), n - 1)
    held = _lowest(S[:, 2], k)  # the puncture is the north pole
    w = sphere_to_plane(S @ HALF_TURN)  # (HALF_TURN is its own inverse and transpose)
    held = held[np.isfinite(w[held])]  # a vertex exactly at the antipode is left free
    k = len(held)
    # (CG starts from the map itself, harmonic but for the chart; a factorisation has no use for it)
    u, info = solve_dirichlet(
        ctx.D,
        held,
        w[held],
        ctx.solver.method,
        lower=ctx.solver.lower,
        share=ctx.solver.factor,
        guess=w,
        backend=ctx.backend,
    )
    T = inverse_stereographic(u) @ HALF_TURN
    before, after = ctx.angle_mean(S), ctx.angle_mean(T)
    kept = after < before
    detail = {"held": int(k), "re_solved": int(n - k), "flipped": int(flipped_faces(T, ctx.F).size)}
    step = Step(
        StepKind.CORRECTION,
        time.perf_counter() - t0,
        {"angle_mean_deg": before},
        {"angle_mean_deg": after},
        kept=kept,
        detail=detail,
        timing="refine",
        info=info,
    )
    return (T if kept else S), [step]


def _lowest(z: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` indices of the smallest entries of ``z``, ties to the lowest indices: the set of a stable
    argsort's first ``k``, by a partition rather than a sort, in index order."""
    t = np.partition(z, k - 1)[k - 1]
    below = np.flatnonzero(z < t)
    return np.concatenate([below, np.flatnonzero(z == t)[: k - len(below)]])


def _repair_step(ctx: MapContext, S: np.ndarray, kind: StepKind, timing: str) -> tuple[np.ndarray, list[Step]]:
    t0 = time.perf_counter()
    T, fix = repair_flips(ctx.V, ctx.F, S, backend=ctx.backend)  # (it counts the flips first: no count here)
    if fix.flipped_before == 0:
        return S, []
    S = T
    detail = {"patch_vertices": fix.patch_vertices, "rings": fix.rings}
    step = Step(
        kind,
        time.perf_counter() - t0,
        {"flipped": fix.flipped_before},
        {"flipped": fix.flipped_after},
        detail=detail,
        timing=timing,
        info=fix,
    )
    return S, [step]


def repair_stage(ctx: MapContext, S: np.ndarray) -> tuple[np.ndarray, list[Step]]:
    """Untangle the paper map's folded triangles (:func:`conformap.refine.repair_flips`)."""
    return _repair_step(ctx, S, StepKind.FLIP_REPAIR, "refine")


def final_repair_stage(ctx: MapContext, S: np.ndarray) -> tuple[np.ndarray, list[Step]]:
    """Untangle triangles folded by a Moebius map, saying so.

    A Moebius map keeps the map conformal but, in crowded regions, rounding can fold a
    tiny triangle: it is repaired locally (the poles, far from it, stay where they are).
    """
    return _repair_step(ctx, S, StepKind.FINAL_REPAIR, "normalize")


def _refine_step(kind: StepKind, info: RefineInfo, **kw: Any) -> Step:
    before = kw.pop("before", {"energy": info.energy_start})
    after = kw.pop("after", {"energy": info.energy_end})
    return Step(kind, info.seconds, before, after, iterations=info.iterations, stopped=info.stopped, info=info, **kw)


def refine_stage(
    ctx: MapContext, S: np.ndarray, iterations: int, max_plain: int | None = None
) -> tuple[np.ndarray, list[Step]]:
    """Lower the angle energy without flipping a triangle (:func:`conformap.refine.refine_angles`,
    with its ``max_plain``).

    A map that still has flipped triangles is left as it is, and the step says so.
    """
    if iterations == 0:
        return S, []
    if flipped_faces(S, ctx.F).size:
        return S, [Step(StepKind.REFINEMENT_SKIPPED)]
    S, info = ctx.refine(S, iterations, max_plain=max_plain)
    return S, [_refine_step(StepKind.ANGLE_REFINEMENT, info)]


def angle_gauge_stage(
    ctx: MapContext, S: np.ndarray, iterations: int, orient: bool = False
) -> tuple[np.ndarray, list[Step]]:
    """The Moebius map with the least angle energy, then up to ``iterations`` more refinement steps from there
    (where it changed the energy by more than :data:`GAUGE_REFINE_CHANGE`).

    The chord triangles' angles depend on the Moebius gauge (much on coarse meshes). The
    gauge is kept only when it lowers the energy and flips nothing (its objective sees a
    sample of faces). With ``orient`` (a map without poles) the Moebius map that turns each
    vertex towards its direction from the centroid (:func:`conformap.maps.mobius_search.direction_fit_mobius`)
    is taken instead where its mean angle error (on the gauge's face sample) is at most
    :data:`ORIENT_MEAN_SLACK` above the angle gauge's: on fine meshes the angle energy barely
    tells boosts apart, and the brains' superior side then lands near the north, the area
    distortion falls and the mean angle error with it on most meshes; where it would cost more
    than the slack, the angle gauge is kept.
    """
    if flipped_faces(S, ctx.F).size:
        return S, []
    t0 = time.perf_counter()
    M, before, after = ctx.angle_mobius(S)
    chosen, T = {"gauge": "least energy"}, None
    if orient:  # (compared on the gauge's face sample; the loser is never applied to every vertex)
        verts, sample = ctx._angle_sample
        U, w = ctx.centroid_directions
        pick = ctx.vertex_sample(ORIENT_VERTICES) if len(S) > ORIENT_VERTICES else slice(None)
        Mo, fit_before, fit_after = direction_fit_mobius(S[pick], U[pick], w[pick])
        if fit_after < fit_before:
            mean_angle = sample.mean(mobius_apply_sphere(M, S[verts]) if after < before else S[verts])
            mean_orient = sample.mean(mobius_apply_sphere(Mo, S[verts]))
            if mean_orient <= (1.0 + ORIENT_MEAN_SLACK) * mean_angle:
                To = mobius_apply_sphere(Mo, S)
                if flipped_faces(To, ctx.F).size == 0:
                    T, after = To, ctx.angle_energy_sample(To)
                    chosen = {
                        "gauge": "centroid directions",
                        "mean_angle_deg": float(mean_orient),
                        "least_energy_mean_angle_deg": float(mean_angle),
                    }
    if T is None and after < before:
        T = mobius_apply_sphere(M, S)
        T = T if flipped_faces(T, ctx.F).size == 0 else None
    kept = T is not None
    figures = ({"energy": before}, {"energy": after})
    if not kept:
        return S, [Step(StepKind.ANGLE_GAUGE, time.perf_counter() - t0, *figures, kept=False)]
    detail = {**chosen, "faces_sampled": min(len(ctx.F), ANGLE_GAUGE_FACES), "faces": len(ctx.F)}
    steps = [Step(StepKind.ANGLE_GAUGE, time.perf_counter() - t0, *figures, detail=detail)]
    if iterations == 0 or abs(after - before) <= GAUGE_REFINE_CHANGE * before:
        return T, steps
    T, again = ctx.refine(T, iterations)
    return T, [*steps, _refine_step(StepKind.GAUGE_REFINEMENT, again)]


def _mean_error_refine(ctx: MapContext, S: np.ndarray, iterations: int, area_trade: float = 0.0):
    """:func:`conformap.refine.refine_angles` with :func:`~conformap.refine.mean_error_loss` from ``S``.

    The loss is scaled by :data:`MEAN_LOSS_SCALE` times the RMS corner error of ``S`` (so the
    preconditioner's step size holds), the area term by ``area_trade`` times that. Returns the
    refined points, the RefineInfo and the mean angle error of ``S`` in degrees.
    """
    err = corner_angles(S, ctx.F) - ctx.theta0
    scale = MEAN_LOSS_SCALE * float(np.sqrt(np.mean(err**2)))
    loss = mean_error_loss(scale)
    T, info = ctx.refine(S, iterations, loss=loss, area_weight=area_trade * scale, scaling="bb1")
    return T, info, float(np.degrees(np.abs(err).mean()))


def mean_error_stage(ctx: MapContext, S: np.ndarray, iterations: int) -> tuple[np.ndarray, list[Step]]:
    """A last refinement on the mean corner error itself, kept only if it lowers the mean.

    A smoothed ``|e|`` with a quartic guard on the worst corners: the angle energy spends
    effort on large errors that the mean weighs less.
    """
    if iterations == 0 or flipped_faces(S, ctx.F).size:
        return S, []
    T, info, mean_before = _mean_error_refine(ctx, S, iterations)
    mean_after = ctx.angle_mean(T)
    kept = mean_after < mean_before
    # (energies stay those of angle_energy's default loss, comparable with the start)
    energy = angle_energy(T if kept else S, ctx.F, ctx.theta0, backend=ctx.backend)[0]
    info = RefineInfo(info.iterations, info.energy_start, energy, info.stopped, info.seconds)
    figures = {"before": {"angle_mean_deg": mean_before}, "after": {"angle_mean_deg": mean_after}}
    return (T if kept else S), [_refine_step(StepKind.MEAN_ERROR_REFINEMENT, info, kept=kept, **figures)]


def polish_stage(ctx: MapContext, S: np.ndarray, iterations: int) -> tuple[np.ndarray, list[Step]]:
    """Refine the patches around the worst corners alone (:func:`conformap.refine.polish_worst`).

    The refinement passes over the whole mesh leave isolated hot spots (the brain's squashed
    triangles, 90 degrees off after fast's pass, 82 after balanced's); a patch around them,
    its border held, is refined in a fraction of a pass's time. Kept where the worst corner
    goes down and the mean stays (the step says which).
    """
    if iterations == 0 or flipped_faces(S, ctx.F).size:
        return S, []
    T, info = polish_worst(
        ctx.V,
        ctx.F,
        S,
        threshold=POLISH_DEGREES,
        iterations=iterations,
        theta0=ctx.theta0,
        cot=ctx.cotangents,
        space=ctx.space,
        backend=ctx.backend,
    )
    if info.faces == 0:
        return S, []
    figures = {"before": {"angle_max_deg": info.max_before}, "after": {"angle_max_deg": info.max_after}}
    # (its steps are the patch's, not whole-mesh steps: not counted against refine_iterations)
    # (no vertices: their patch would hold more than half the mesh, and polish_worst leaves it)
    detail = {"faces": info.faces, "vertices": info.vertices, "steps": info.iterations, "threshold_deg": POLISH_DEGREES}
    return T, [
        Step(
            StepKind.POLISH,
            info.seconds,
            **figures,
            kept=info.kept,
            detail=detail,
            timing="refine",
            info=info,
        )
    ]


def area_refine_stage(ctx: MapContext, S: np.ndarray, iterations: int) -> tuple[np.ndarray, list[Step]]:
    """Refine the mean angle error in the area gauge with a small area term; kept if it lowers the area term.

    The Moebius map that balances area changes the chord triangles' angles, and the
    discretised map's triangle areas scatter about the smooth conformal factor; a mean-error
    refinement with :func:`conformap.refine.log_area_energy` weighted :data:`AREA_TRADE`
    (relative to the angle loss) lowers both. A triangle
    the Moebius map folded is repaired first.
    """
    S, steps = final_repair_stage(ctx, S)
    if iterations == 0 or flipped_faces(S, ctx.F).size:
        return S, steps
    T, info, mean_before = _mean_error_refine(ctx, S, iterations, AREA_TRADE)
    before, after = ctx.log_area_mean(S), ctx.log_area_mean(T)
    mean_after = ctx.angle_mean(T)
    kept = after < before
    figures = {
        "before": {"log_area_mean_abs": before, "angle_mean_deg": mean_before},
        "after": {"log_area_mean_abs": after, "angle_mean_deg": mean_after},
    }
    steps.append(_refine_step(StepKind.AREA_REFINEMENT, info, kept=kept, **figures))
    return (T if kept else S), steps


def chain_refine_info(steps: list[Step]) -> RefineInfo | None:
    """One RefineInfo for the conformal method's refinements (angle, gauge, mean error) as they ran."""
    infos = [
        s.info
        for s in steps
        if s.kind in (StepKind.ANGLE_REFINEMENT, StepKind.GAUGE_REFINEMENT, StepKind.MEAN_ERROR_REFINEMENT)
        and s.kept
        and s.info is not None
    ]
    if not infos:
        return None
    return RefineInfo(
        sum(i.iterations for i in infos),
        infos[0].energy_start,
        infos[-1].energy_end,
        infos[-1].stopped,
        sum(i.seconds for i in infos),
    )


def first_repair_info(steps: list[Step]) -> RepairInfo | None:
    """The RepairInfo of the flip repair of the paper's map, if one ran."""
    return next((s.info for s in steps if s.kind is StepKind.FLIP_REPAIR), None)
