"""The descent: preconditioned steps, then L-BFGS on the same preconditioner, with a line search that flips nothing."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from conformap._compiled import kernels as _kernels
from conformap.linalg.laplacian import cotangents
from conformap.mesh.distortion import corner_angles, flipped_faces
from conformap.mesh.geometry import faces_touching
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


#: Steps in a row with a small gain, each cut short by a triangle about to flip, that end a run.
STALL_STEPS = 3


#: Steps over which a plain retry's pace is measured against the quasi-Newton run it races.
RACE_GRACE = 5


#: Budgets up to which a ``"bb1"`` run that stops early is raced by a ``"bb2"`` one (see refine_angles).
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


#: Share of a quasi-Newton run's steps cut short by a triangle about to flip above which
#: plain preconditioned steps are raced against it.
WALLED_SHARE = 0.5


def _lbfgs_direction(G: np.ndarray, W: np.ndarray, history: list, lu, scaling: str = "bb2") -> np.ndarray:
    """``H G`` for the L-BFGS inverse Hessian built on ``lu`` (the preconditioner ``K``) as its start.

    ``W`` is ``K^-1 G`` and each pair ``(s, y, 1 / y.s, K^-1 y)`` carries its own solve, so by
    linearity the start's ``K^-1 q`` needs no solve here: one solve a step in all (the bb2
    scaling would otherwise need a second, of ``y``). The start is ``gamma K^-1`` with ``gamma`` from the newest pair:
    ``"bb2"`` ``s.y / y.K^-1 y``, ``"bb1"`` ``s.K s / s.y`` (``lu.matrix`` is ``K``).
    """
    # (each pair's dot product and updates in one compiled pass where the kernels are at hand, in
    # place of some 30 calls of numpy)
    kernels = _kernels.available_points(len(G)) if all(_c_arrays(h[:2] + h[3:]) for h in history) else None
    q, u = G.copy(), W.copy()
    alphas = []
    for s, y, rho, Z in reversed(history):
        if kernels is not None:
            a = kernels.pair_back(s, y, Z, rho, q, u)
        else:
            a = rho * _dot(s, q)
            _axpy(-a, y, q)
            _axpy(-a, Z, u)  # (u = K^-1 q throughout)
        alphas.append(a)
    if history:
        # Scale the start like the newest pair's curvature (s.y / y.K^-1 y, Nocedal and Wright 7.20
        # with K as the metric): unscaled, the steps overshot 4-8 times on armadillo.
        # "bb1" (s.K s / s.y, the longer of Barzilai and Borwein's two): on the mean error's long
        # runs it goes on where "bb2" stalls.
        s, y, rho, Z = history[-1]
        if scaling == "bb1":
            r = u * (lu.quadratic(s) * rho)
        else:
            r = u * (1.0 / (rho * _dot(y, Z)))
    else:
        r = u
    for (s, y, rho, _), a in zip(history, reversed(alphas), strict=True):
        if kernels is not None:
            kernels.pair_forward(y, s, rho, a, r)
        else:
            _axpy(a - rho * _dot(y, r), s, r)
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
        Called after each step with the steps taken so far (every run's: a rerun or a race
        below counts on), e.g. to show that a long pass moves.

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
    energy = _objective(V, F, theta0, tau, loss, area_weight)
    start = energy(P0, gradient=True)  # (every run below starts from it: evaluated once)
    flipped = flipped_faces(P0, F).size
    if flipped:
        raise ValueError(f"refine_angles needs a map without flipped triangles; {flipped} are flipped")
    # (one preconditioner for every run below, and for the caller's next pass when it gives a slot)
    slot = PreconditionerSlot() if preconditioner is None else preconditioner
    common = {"space": space, "slot": slot, "start": start, "max_plain": max_plain, "on_step": None}
    if progress is not None:
        taken = itertools.count(1)
        common["on_step"] = lambda: progress(next(taken))
    P, E0, E, it, stopped, walled, trace = _descend(
        P0, F, energy, cot, iterations, rtol, refactor_every, quasi_newton=True, scaling=scaling, **common
    )
    if scaling == "bb1" and stopped == "converged" and it < iterations <= BB1_RETRY_MAX:
        # bb1's long steps can stall against slivers about to flip: a short run that stops early
        # is run again with bb2 from the start, the better kept (long runs, best's, are not).
        P2, _, E2, it2, stopped2, walled2, trace2 = _descend(
            P0, F, energy, cot, iterations, rtol, refactor_every, quasi_newton=True, scaling="bb2", **common
        )
        if E2 < E:  # (the race below looks at the run kept, not at the last one run)
            P, E, stopped, walled, trace = P2, E2, stopped2, walled2, trace2
        it += it2
    if stopped != "iterations" and walled > WALLED_SHARE and it < iterations:
        # Most quasi-Newton steps were cut short by triangles about to flip (input slivers,
        # whose angles barely change as they degenerate): such runs can stall against
        # that wall, so race plain preconditioned steps against it from the start, given up
        # once they fall behind, and keep the better. Both runs share the step budget.
        P2, _, E2, it2, stopped2, _, _ = _descend(
            P0, F, energy, cot, iterations - it, rtol, refactor_every, quasi_newton=False, rival=trace, **common
        )
        if E2 < E:
            P, E, it, stopped = P2, E2, it + it2, stopped2
    return P, RefineInfo(it, E0, E, stopped, time.perf_counter() - t0)


def _descend(
    P,
    F,
    energy,
    cot,
    iterations,
    rtol,
    refactor_every,
    *,
    quasi_newton,
    rival=None,
    scaling="bb2",
    space=SPHERE,
    slot,
    start=None,
    max_plain=None,
    on_step=None,
):
    """The descent loop of :func:`refine_angles`: L-BFGS on the preconditioner, or plain preconditioned steps.

    Returns the points, the start and end energies, the steps taken, why it stopped,
    the share of steps whose first trial would have flipped a triangle and the energy
    after each step. With ``rival`` (another run's energies per step) the run stops
    (``"behind"``) once, at its pace over the last ``RACE_GRACE`` steps, it would not get
    below the rival's final energy within the budget. ``start``: ``energy(P, gradient=True)``, where
    the caller has it. ``max_plain``: see :func:`refine_angles`. ``on_step``: called after each step.
    A ``"bb1"`` run whose quasi-Newton steps are taken at under :data:`TINY_STEP` of their length
    :data:`TINY_RUN` times in a row goes on with ``"bb2"``.
    """
    E, G, _, area2 = energy(P, gradient=True) if start is None else start
    E0, step, stopped, it, walled = E, 1.0, "iterations", 0, 0
    lu = None
    history: list[tuple[np.ndarray, ...]] = []  # L-BFGS pairs (s, y, 1 / y.s, K^-1 y)
    qn_on = False  # plain preconditioned steps first: they take the large early corrections best
    G = space.tangent(G, P)
    W = W_last = None  # K^-1 G, the step's one solve; K^-1 G of the step before
    trace: list[float] = []
    stall = tiny = 0  # (tiny: quasi-Newton steps in a row taken at under TINY_STEP)
    for it in range(1, iterations + 1):
        refactor = lu is None or (it - 1) % refactor_every == 0
        lu, W = _step_solve(lu, refactor, G, W, W_last, history, (F, cot, area2, slot))
        d = space.gauge_free(space.tangent(-_lbfgs_direction(G, W, history if qn_on else [], lu, scaling), P), P)
        slope = _dot(G, d)
        if slope >= 0 and qn_on:  # not a descent direction: restart from the preconditioned gradient
            history.clear()
            d = space.gauge_free(space.tangent(-W, P), P)
            slope = _dot(G, d)
        if slope >= 0:
            stopped = "converged"
            break
        step = 1.0 if qn_on and history else min(1.0, PLAIN_GROWTH * step)
        cubic = _orientation_cubic(P, d, F)
        found, blocked = _line_search(P, d, slope, step, E, F, energy, cubic, space=space)
        walled += blocked
        if blocked:
            found = _try_frozen(P, d, G, slope, step, E, F, energy, cubic, found, space)
        if found is None:
            if qn_on:  # the quasi-Newton direction led nowhere: go on with plain preconditioned steps
                qn_on = quasi_newton = False
                history.clear()
                continue
            stopped = "line search"
            it -= 1
            break
        Q, E2, step, G2, a2 = found
        tiny = tiny + 1 if qn_on and history and step < TINY_STEP else 0
        scaling = "bb2" if tiny >= TINY_RUN else scaling
        if G2 is None:  # (a later trial, evaluated without its gradient)
            E2, G2, _, a2 = energy(Q, gradient=True)
        G2 = space.tangent(G2, Q)
        if quasi_newton:  # (switched off for good after a stall; its K^-1 y comes with the next solve)
            _remember(history, P, Q, G, G2, space)
        P, G, W, W_last, area2 = Q, G2, None, W, a2
        gain = (E - E2) / E if E > 0 else 0.0
        E = E2
        trace.append(E)
        if on_step is not None:
            on_step()
        if rival and it > RACE_GRACE and E > rival[-1]:
            # Given up when, at its recent pace, it would not reach the rival's end within the budget.
            pace = (trace[-1 - RACE_GRACE] - E) / RACE_GRACE
            if pace <= 0 or (E - rival[-1]) / pace > iterations - it:
                stopped = "behind"
                break
        stall = stall + 1 if gain < rtol else 0
        if gain < rtol and (not blocked or stall >= STALL_STEPS):
            # (a small gain from a step cut short by a triangle about to flip is no sign of
            # convergence: the next direction may well go round it)
            if qn_on:  # a stalled quasi-Newton run: go on with plain preconditioned steps for good
                qn_on = quasi_newton = False
                history.clear()
                stall = 0
                continue
            stopped = "converged"
            break
        if quasi_newton and not qn_on and (gain < QN_SWITCH or (max_plain is not None and it >= max_plain)):
            qn_on = True  # plain steps have reached their slow, linear phase (or their count): L-BFGS
    return P, E0, E, it, stopped, walled / max(it, 1), trace


def _try_frozen(P, d, G, slope, step, E, F, energy, cubic, found, space=SPHERE):
    """A step blocked by near-degenerate triangles, tried again with their corners held still.

    Near-degenerate triangles can cut every step short; the full step is also tried with the
    corners of the blocking triangles held still (up to :data:`FREEZE_ROUNDS` times, as more
    triangles block), and whichever of ``found`` and this is lower is returned.
    """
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
        c[:, near] = _orientation_cubic(P, d2, F[near])
    if slope2 < 0 and d2 is not d:
        other, _ = _line_search(P, d2, slope2, step, E, F, energy, c, halvings=2, space=space)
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


def _remember(history: list, P, Q, G, G2, space=SPHERE) -> None:
    """Add the L-BFGS pair of the step ``P -> Q`` (gradients ``G``, ``G2``) if its curvature is positive.

    ``y = G2 - G`` without moving ``G`` to ``Q``'s tangent plane, so that ``K^-1 y`` is the
    difference of the two steps' solves (:func:`_step_solve` fills it in with the next one); ``s``
    lies in that plane, so ``s.y`` is the same either way.
    """
    sk, yk = space.tangent(Q - P, Q), G2 - G
    ys = _dot(yk, sk)
    if ys > CURVATURE_RTOL * float(np.sqrt(_dot(yk, yk) * _dot(sk, sk))):  # curvature condition
        history.append((sk, yk, 1.0 / ys, None))  # (K^-1 y: None until the next solve)
        del history[:-LBFGS_MEMORY]


def _line_search(P, d, slope, step, E, F, energy, cubic, halvings=40, space=SPHERE):
    """Backtrack from ``step`` along ``d`` to a point that lowers the energy enough and flips nothing.

    Returns ``((Q, E2, step, G2, area2) or None, blocked)``, ``blocked`` when the first trial would
    have flipped a triangle. ``cubic`` is :func:`_orientation_cubic` of ``P`` and ``d``. The first
    trial is evaluated with its gradient (``G2``, ``area2``; None after a later trial): it is
    taken most of the time, and the gradient costs a sixth of an evaluation where a second
    evaluation would cost a whole one. With the compiled kernels every trial is (the gradient
    costs little more than the energy there): a later trial taken needs no second evaluation.
    """
    blocked = None
    every = _kernels.available(len(F)) is not None
    first = True
    for _ in range(halvings):
        if not _all_keep_orientation(cubic, step):
            blocked = True if blocked is None else blocked
        else:
            Q = space.retract(P, step, d)
            E2, G2, det2, area2 = energy(Q, gradient=first or every)
            first = False
            feasible = bool(np.all(det2 > 0))  # the cubic's sign, checked once more after rounding
            blocked = (not feasible) if blocked is None else blocked
            if feasible and E2 <= E + ARMIJO * step * slope:
                return (Q, E2, step, G2, area2), blocked
        step *= 0.5
        if step < MIN_STEP:
            break
    return None, bool(blocked)
