"""The descent: preconditioned steps, then L-BFGS on the same preconditioner, with a line search that flips nothing."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from conformap.backend import Backend, resolve_backend
from conformap.linalg.laplacian import cotangents
from conformap.mesh.distortion import corner_angles, flipped_faces
from conformap.mesh.topology import faces_touching
from conformap.refine.energies import TAU, _objective
from conformap.refine.preconditioner import PreconditionerSlot, _preconditioner
from conformap.refine.spaces import (
    SPHERE,
    SphereSpace,
    _all_keep_orientation,
    _axpy,
    _c_arrays,
    _dot,
    _keeps_orientation,
    _orientation_cubic,
)

#: Relative energy gain per step below which a refinement has converged.
REFINE_RTOL = 1e-5


#: Line search: sufficient decrease (Armijo) and the shortest step tried, relative to a full one.
ARMIJO = 1e-4


MIN_STEP = 1e-12


#: Steps between refactorisations of the preconditioner (the image's triangle sizes drift slowly
#: once the gauge is fixed).
REFACTOR_EVERY = 25


#: An L-BFGS pair is kept only when ``y.s`` exceeds this times ``|y| |s|`` (positive curvature).
CURVATURE_RTOL = 1e-12


@dataclass
class RefineInfo:
    """What :func:`refine_angles` did.

    Attributes
    ----------
    iterations : int
    energy_start, energy_end : float
        The angle energy before and after (radians squared, summed over corners).
    stopped : str
        ``"converged"``, ``"iterations"`` (the budget ran out) or ``"line search"``
        (no step lowered the energy without flipping a triangle).
    seconds : float
    """

    iterations: int
    energy_start: float
    energy_end: float
    stopped: str
    seconds: float


#: Times per step the corners of triangles that would flip are held still before the step is halved.
FREEZE_ROUNDS = 3


#: Budgets up to which a ``"bb1"`` run that stops early is run again with ``"bb2"`` (see
#: :func:`refine_angles`): on a mesh full of slivers it had stalled at a mean half as large again.
BB1_RETRY_MAX = 50


#: Pairs kept by the L-BFGS update of the preconditioned steps.
LBFGS_MEMORY = 6


#: A plain step's first trial is this times the step before it.
PLAIN_GROWTH = 2.0


#: Quasi-Newton steps in a row taken at under ``TINY_STEP`` of their length after which a ``"bb1"``
#: run goes on with ``"bb2"``: its scale is then off by as much, where otherwise a tiny step is an
#: isolated event from which bb1 recovers.
TINY_STEP = 1e-6


TINY_RUN = 5


#: Relative energy gain per plain step below which the descent switches to L-BFGS (or after
#: ``max_plain`` plain steps, where :func:`refine_angles` is given one: the fast preset's).
QN_SWITCH = 1e-2


def _lbfgs_direction(G: np.ndarray, W: np.ndarray, history: list, lu, scaling: str = "bb2", kernels=None) -> np.ndarray:
    """``H G`` for the L-BFGS inverse Hessian built on ``lu`` (the preconditioner ``K``) as its start.

    ``W`` is ``K^-1 G`` and each pair ``(s, y, 1 / y.s, K^-1 y)`` carries its own solve, so by
    linearity the start's ``K^-1 q`` needs no solve here: one solve a step in all (the bb2
    scaling would otherwise need a second, of ``y``). The start is ``gamma K^-1`` with ``gamma`` from the newest pair:
    ``"bb2"`` ``s.y / y.K^-1 y``, ``"bb1"`` ``s.K s / s.y`` (``lu.matrix`` is ``K``). ``kernels``:
    the run's vertex-wise kernels, or None.
    """
    # (each pair's dot product and updates in one compiled pass where the kernels are at hand, in
    # place of some 30 calls of numpy)
    paired = kernels if all(_c_arrays(h[:2] + h[3:]) for h in history) else None
    q, u = G.copy(), W.copy()
    alphas = []
    for s, y, rho, Z in reversed(history):
        if paired is not None:
            a = paired.pair_back(s, y, Z, rho, q, u)
        else:
            a = rho * _dot(s, q)
            _axpy(-a, y, q, kernels)
            _axpy(-a, Z, u, kernels)  # (u = K^-1 q throughout)
        alphas.append(a)
    if history:
        # Scale the start like the newest pair's curvature (s.y / y.K^-1 y, Nocedal and Wright 7.20
        # with K as the metric): unscaled, the steps overshot 4-8 times on armadillo.
        # "bb1" (s.K s / s.y, the longer of Barzilai and Borwein's two): on the mean error's long
        # runs it goes on where "bb2" stalls.
        s, y, rho, Z = history[-1]
        if scaling == "bb1":
            r = u * (lu.quadratic(s, kernels) * rho)
        else:
            r = u * (1.0 / (rho * _dot(y, Z)))
    else:
        r = u
    for (s, y, rho, _), a in zip(history, reversed(alphas), strict=True):
        if paired is not None:
            paired.pair_forward(y, s, rho, a, r)
        else:
            _axpy(a - rho * _dot(y, r), s, r, kernels)
    return r


def refine_angles(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    iterations: int = 40,
    tau: float = TAU,
    rtol: float = REFINE_RTOL,
    refactor_every: int = REFACTOR_EVERY,
    loss: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    area_weight: float = 0.0,
    theta0: np.ndarray | None = None,
    cot: np.ndarray | None = None,
    scaling: str = "bb2",
    space: SphereSpace = SPHERE,
    preconditioner: PreconditionerSlot | None = None,
    max_plain: int | None = None,
    progress: Callable[[int], None] | None = None,
    backend: Backend | None = None,
) -> tuple[np.ndarray, RefineInfo]:
    """Lower the corner-angle error of a bijective map to the sphere, keeping it bijective.

    Parameters
    ----------
    V : (n, 3) float array, the input surface
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array of unit vectors with no flipped triangle
    iterations : int
        Most preconditioned descent steps.
    tau : float
        See :func:`angle_energy`.
    rtol : float
        Stop when a step lowers the energy by less than this fraction.
    refactor_every : int
        Steps between refactorisations of the preconditioner.
    loss : callable, optional
        Per-corner loss of the angle error, see :func:`angle_energy`.
    area_weight : float
        Adds :func:`log_area_energy` with this weight (0: angles only), trading a little
        angle error for less area distortion.
    theta0, cot : (m, 3) float arrays, optional
        The input's corner angles and their cotangents, when already at hand (several passes).
    scaling : {"bb2", "bb1"}
        How the quasi-Newton start is scaled (see ``_lbfgs_direction``); the mean-error
        refinement uses ``"bb1"``.
    space : SphereSpace, optional
        Where the points move (default the unit sphere; :mod:`conformap.maps.disk` gives the plane's).
    preconditioner : PreconditionerSlot, optional
        Where the preconditioner is kept for the next pass over the same mesh (the map's passes share one).
    max_plain : int, optional
        Plain preconditioned steps before the L-BFGS ones at most (default: until one gains less
        than :data:`QN_SWITCH`; see :data:`conformap.maps.options.QUALITY_MAX_PLAIN`).
    progress : callable, optional
        Called after each step with the steps taken so far, e.g. to show that a long pass moves.
    backend : Backend, optional
        Whose compiled kernels the passes use for this mesh's size (default the environment's:
        :func:`conformap.backend.resolve_backend`); chosen once, before the first step.

    Returns
    -------
    S2 : (n, 3) float array of unit vectors, no flipped triangle
    info : RefineInfo

    Raises
    ------
    ValueError
        If ``S`` has flipped triangles (repair them first with :func:`repair_flips`).

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery, sphere_map
    >>> from conformap.mesh.distortion import angle_distortion
    >>> V, F = gallery.bumpy_sphere(2)
    >>> m = sphere_map(V, F, method="paper")
    >>> S2, info = refine_angles(m.V, m.F, m.S)
    >>> bool(angle_distortion(V, S2, F).mean() < 0.5 * angle_distortion(V, m.S, F).mean())
    True
    >>> info.energy_end < info.energy_start
    True
    """
    t0 = time.perf_counter()
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    P0 = np.array(S, dtype=float)
    theta0 = corner_angles(V, F) if theta0 is None else theta0
    cot = cotangents(V, F) if cot is None else cot
    flipped = flipped_faces(P0, F).size
    if flipped:
        raise ValueError(f"refine_angles needs a map without flipped triangles; {flipped} are flipped")
    backend = resolve_backend() if backend is None else backend
    energy = _objective(V, F, theta0, tau, loss, area_weight, backend)
    slot = PreconditionerSlot() if preconditioner is None else preconditioner
    problem = _Problem(F, energy, cot, space, slot, backend.faces(len(F)), backend.points(len(P0)))
    params = Descent(iterations, rtol, refactor_every, scaling, max_plain)
    on_step = None
    if progress is not None:
        taken = itertools.count(1)

        def on_step():
            progress(next(taken))

    start = energy(P0, gradient=True)
    run = _descend(P0, start, problem, params, on_step)
    if params.scaling == "bb1" and run.stopped == "converged" and run.iterations < iterations <= BB1_RETRY_MAX:
        # bb1's long steps can stall against slivers about to flip: a short run that stops early
        # is run again with bb2 from the start, the better kept, both runs' steps counted.
        again = _descend(P0, start, problem, replace(params, scaling="bb2"), on_step)
        best = again if again.energy_end < run.energy_end else run
        run = replace(best, iterations=run.iterations + again.iterations)
    return run.P, RefineInfo(run.iterations, run.energy_start, run.energy_end, run.stopped, time.perf_counter() - t0)


@dataclass(frozen=True)
class Descent:
    """The parameters of one descent (a refinement pass).

    Attributes
    ----------
    iterations : int
        Steps at most.
    rtol : float
        A step that lowers the energy by less than this fraction ends the run (or its L-BFGS phase).
    refactor_every : int
        Steps between refactorisations of the preconditioner.
    scaling : {"bb2", "bb1"}
        How the L-BFGS start is scaled (:func:`_lbfgs_direction`).
    max_plain : int or None
        Plain preconditioned steps at most before the L-BFGS ones (None: until one gains less
        than :data:`QN_SWITCH`).
    """

    iterations: int = 40
    rtol: float = REFINE_RTOL
    refactor_every: int = REFACTOR_EVERY
    scaling: str = "bb2"
    max_plain: int | None = None


@dataclass(frozen=True)
class _Problem:
    """What a descent minimises and where: the faces, the energy (with its gradient), the input's
    cotangents (for the preconditioner), the space the points move in, the preconditioner's slot,
    and the compiled kernels for its faces and its points (None: numpy)."""

    F: np.ndarray
    energy: Callable
    cot: np.ndarray
    space: SphereSpace
    slot: PreconditionerSlot
    face_kernels: Any = None
    point_kernels: Any = None

    def tangent(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return self.space.tangent(X, P, self.point_kernels)


@dataclass
class _Run:
    """What a descent did: the points, the energies, the steps taken and why it stopped."""

    P: np.ndarray
    energy_start: float
    energy_end: float
    iterations: int
    stopped: str


class _Phase:
    """Plain preconditioned steps first (they take the large early corrections best), then L-BFGS
    once a plain step gains less than :data:`QN_SWITCH` (or after ``max_plain``), back to plain
    steps for good when the L-BFGS ones stall or lead nowhere."""

    def __init__(self, max_plain: int | None):
        self.max_plain, self.lbfgs, self.allowed = max_plain, False, True
        self.history: list[tuple[np.ndarray, ...]] = []  # L-BFGS pairs (s, y, 1 / y.s, K^-1 y)

    def pairs(self) -> list:
        return self.history if self.lbfgs else []

    def give_up(self) -> bool:
        """Back to plain steps for good; False where they were taken already (the run ends)."""
        was = self.lbfgs
        self.lbfgs = self.allowed = False
        self.history.clear()
        return was

    def after(self, gain: float, it: int) -> None:
        slow = gain < QN_SWITCH or (self.max_plain is not None and it >= self.max_plain)
        self.lbfgs = self.lbfgs or (self.allowed and slow)


def _descend(P, start, problem: _Problem, params: Descent, on_step=None) -> _Run:
    """The descent loop of :func:`refine_angles` from ``P``, whose ``energy(P, gradient=True)`` is ``start``.

    Each step solves the preconditioner once, takes the L-BFGS (or plain) direction in the
    space's tangent plane, and a line search that flips nothing (:func:`_feasible_step`). A
    ``"bb1"`` run whose L-BFGS steps are taken at under :data:`TINY_STEP` of their length
    :data:`TINY_RUN` times in a row goes on with ``"bb2"``: its scale is off.
    """
    E, G, _, area2 = start
    E0, step, stopped, it, scaling, tiny = E, 1.0, "iterations", 0, params.scaling, 0
    phase = _Phase(params.max_plain)
    lu = W = W_last = None  # the preconditioner; K^-1 G, the step's one solve; K^-1 G of the step before
    G = problem.tangent(G, P)
    for it in range(1, params.iterations + 1):
        refactor = lu is None or (it - 1) % params.refactor_every == 0
        lu, W = _step_solve(lu, refactor, G, W, W_last, phase.history, (problem.F, problem.cot, area2, problem.slot))
        d, slope = _direction(P, G, W, phase, lu, scaling, problem)
        if slope >= 0:
            stopped = "converged"
            break
        step = 1.0 if phase.pairs() else min(1.0, PLAIN_GROWTH * step)
        found = _feasible_step(P, d, G, slope, step, E, problem)
        if found is None:
            if phase.give_up():  # (the L-BFGS direction led nowhere: plain steps from here)
                continue
            stopped, it = "line search", it - 1
            break
        Q, E2, step, G2, area2 = _evaluated(found, problem)
        tiny = tiny + 1 if phase.pairs() and step < TINY_STEP else 0
        scaling = "bb2" if tiny >= TINY_RUN else scaling
        if phase.allowed:  # (its K^-1 y comes with the next solve)
            _remember(phase.history, P, Q, G, G2, problem)
        gain = (E - E2) / E if E > 0 else 0.0
        P, G, W, W_last, E = Q, G2, None, W, E2
        if on_step is not None:
            on_step()
        if gain < params.rtol:
            if phase.give_up():  # (a stalled L-BFGS run: plain steps from here)
                continue
            stopped = "converged"
            break
        phase.after(gain, it)
    return _Run(P, E0, E, it, stopped)


def _direction(P, G, W, phase: _Phase, lu, scaling: str, problem: _Problem):
    """The step's direction (L-BFGS's, or the preconditioned gradient where that is no descent) and its slope."""
    k, free = problem.point_kernels, problem.space.gauge_free
    d = free(problem.tangent(-_lbfgs_direction(G, W, phase.pairs(), lu, scaling, k), P), P, k)
    slope = _dot(G, d)
    if slope >= 0 and phase.lbfgs:  # not a descent direction: restart from the preconditioned gradient
        phase.history.clear()
        d = free(problem.tangent(-W, P), P, k)
        slope = _dot(G, d)
    return d, slope


def _feasible_step(P, d, G, slope, step, E, problem: _Problem):
    """The line search along ``d``; a step blocked by a triangle about to flip is also tried with the
    blocking corners held still (:func:`_try_frozen`). ``(Q, E2, step, G2, area2)`` or None."""
    cubic = _orientation_cubic(P, d, problem.F, problem.face_kernels)
    found, blocked = _line_search(P, d, slope, step, E, problem, cubic)
    if blocked:
        found = _try_frozen(P, d, G, slope, step, E, problem, cubic, found)
    return found


def _evaluated(found, problem: _Problem):
    """The line search's point with its gradient (a later trial is evaluated without one), in the tangent plane."""
    Q, E2, step, G2, area2 = found
    if G2 is None:
        E2, G2, _, area2 = problem.energy(Q, gradient=True)
    return Q, E2, step, problem.tangent(G2, Q), area2


def _try_frozen(P, d, G, slope, step, E, problem: _Problem, cubic, found):
    """A step blocked by near-degenerate triangles, tried again with their corners held still.

    Near-degenerate triangles can cut every step short; the full step is also tried with the
    corners of the blocking triangles held still (up to :data:`FREEZE_ROUNDS` times, as more
    triangles block), and whichever of ``found`` and this is lower is returned.
    """
    F = problem.F
    d2, slope2, c = d, slope, cubic.copy()
    for _ in range(FREEZE_ROUNDS):
        hit = ~_keeps_orientation(c, step)
        if not hit.any():
            break
        held = np.zeros(len(P), dtype=bool)
        held[F[hit].ravel()] = True
        d2 = d2.copy()
        d2[held] = 0.0
        slope2 = _dot(G, d2)
        near = np.flatnonzero(faces_touching(held, F))  # only these faces' cubics change
        c[:, near] = _orientation_cubic(P, d2, F[near], problem.face_kernels)
    if slope2 < 0 and d2 is not d:
        other, _ = _line_search(P, d2, slope2, step, E, problem, c, halvings=2)
        if other is not None and (found is None or other[1] < found[1]):
            return other
    return found


def _step_solve(lu, refactor: bool, G: np.ndarray, W, W_last, history: list, refactor_with: tuple):
    """The preconditioner ``K`` and ``W = K^-1 G`` for a step: ``K`` refactorised where ``refactor``
    (from ``refactor_with``, ``(F, cot, area2, slot)``; every pair gets its ``K^-1 y`` anew), else
    ``W`` solved where it is None, the newest pair's ``K^-1 y = W - W_last`` with it.

    Solved when a step needs it, not as the step before ends: a run's last step needs none (one
    solve fewer a pass), nor does a step after which the run stops.
    """
    if refactor:
        F, cot, area2, slot = refactor_with
        lu = _preconditioner(F, cot, area2, len(G), slot)
        W = lu.solve(G)
        _resolve_pairs(history, lu)
    elif W is None:
        W = lu.solve(G)
        if history and history[-1][3] is None:
            s, y, rho, _ = history[-1]
            history[-1] = (s, y, rho, W - W_last)
    return lu, W


def _resolve_pairs(history: list, lu) -> None:
    """Give the L-BFGS pairs their ``K^-1 y`` anew, for a refactorised preconditioner ``lu`` (one solve)."""
    if history:
        Zs = np.split(lu.solve(np.concatenate([h[1] for h in history], axis=1)), len(history), axis=1)
        # (each its own C-contiguous copy, as the compiled two-loop takes them, not a column slice)
        history[:] = [(s, y, rho, np.ascontiguousarray(Z)) for (s, y, rho, _), Z in zip(history, Zs, strict=True)]


def _remember(history: list, P, Q, G, G2, problem: _Problem) -> None:
    """Add the L-BFGS pair of the step ``P -> Q`` (gradients ``G``, ``G2``) if its curvature is positive.

    ``y = G2 - G`` without moving ``G`` to ``Q``'s tangent plane, so that ``K^-1 y`` is the
    difference of the two steps' solves (:func:`_step_solve` fills it in with the next one); ``s``
    lies in that plane, so ``s.y`` is the same either way.
    """
    sk, yk = problem.tangent(Q - P, Q), G2 - G
    ys = _dot(yk, sk)
    if ys > CURVATURE_RTOL * float(np.sqrt(_dot(yk, yk) * _dot(sk, sk))):  # curvature condition
        history.append((sk, yk, 1.0 / ys, None))  # (K^-1 y: None until the next solve)
        del history[:-LBFGS_MEMORY]


def _line_search(P, d, slope, step, E, problem: _Problem, cubic, halvings=40):
    """Backtrack from ``step`` along ``d`` to a point that lowers the energy enough and flips nothing.

    Returns ``((Q, E2, step, G2, area2) or None, blocked)``, ``blocked`` when the first trial would
    have flipped a triangle. ``cubic`` is :func:`_orientation_cubic` of ``P`` and ``d``. The first
    trial is evaluated with its gradient (``G2``, ``area2``; None after a later trial): it is
    taken most of the time, and the gradient costs a sixth of an evaluation where a second
    evaluation would cost a whole one. With the compiled kernels every trial is (the gradient
    costs little more than the energy there): a later trial taken needs no second evaluation.
    """
    blocked = None
    every = problem.face_kernels is not None
    first = True
    for _ in range(halvings):
        if not _all_keep_orientation(cubic, step, problem.face_kernels):
            blocked = True if blocked is None else blocked
        else:
            Q = problem.space.retract(P, step, d, problem.point_kernels)
            E2, G2, det2, area2 = problem.energy(Q, gradient=first or every)
            first = False
            feasible = bool(np.all(det2 > 0))  # the cubic's sign, checked once more after rounding
            blocked = (not feasible) if blocked is None else blocked
            if feasible and E2 <= E + ARMIJO * step * slope:
                return (Q, E2, step, G2, area2), blocked
        step *= 0.5
        if step < MIN_STEP:
            break
    return None, bool(blocked)
