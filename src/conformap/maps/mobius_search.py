"""The searches over Moebius maps: the one that sends three vertices to the poles and the meridian,
the one of least angle energy or area distortion (Newton over boosts), the one towards given directions."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from conformap._numeric import dot_rows, fixed_sample, weighted_median
from conformap.maps.mobius import (
    best_rotation,
    boost,
    boost_mobius,
    mobius_apply_sphere,
    mobius_compose,
    mobius_from_points,
)
from conformap.mesh.geometry import face_areas
from conformap.mesh.projection import homogeneous_to_sphere, sphere_to_homogeneous, sphere_to_plane

#: Searches over Moebius parameters: the dilation's tolerance (Brent),
#: the relative objective change that ends a search, Nelder-Mead's start simplex, its parameter
#: tolerance and its most evaluations. The parameters are log-scale and plane shifts of order 1,
#: so 1e-3 in them is far below what any figure a user reads can show.
DILATION_TOL = 1e-6


#: The angle gauge's Newton search: its most steps, the boost step of its Hessian's forward
#: differences (small against the gauge's scale of order 1, large against the points' rounding:
#: tiny image triangles have huge gradients), and its smallest backtracked step.
NEWTON_MAXITER = 20


HESSIAN_STEP = 1e-4


MIN_NEWTON_STEP = 1e-6


#: The longest Newton step, in boost rapidity (a factor e in the stereographic chart).
MAX_NEWTON_STEP = 1.0


SEARCH_FTOL = 1e-7


#: The relative gain (or Newton decrement) below which the Newton search over boosts stops. Its
#: first two or three steps take nearly all of the gain, but not all of what a long refinement
#: after it builds on (``best`` loses most with a looser tolerance). With BFGS updates
#: (:func:`_newton`) the last steps cost a gradient each.
NEWTON_RTOL = 1e-7


SIMPLEX_SIZE = 0.02


SIMPLEX_XTOL = 1e-3


SIMPLEX_MAXFEV = 600


#: The axis whose boosts are the dilations about the poles (``z -> e^t z`` in the plane).
POLE_AXIS = np.array([0.0, 0.0, 1.0])


POLE_AXIS.flags.writeable = False


#: The value a search sees for a forbidden candidate (a flipped or collapsed triangle).
FORBIDDEN = 1e300


#: Above this many faces the area search first runs on a fixed sample of AREA_COARSE_FACES faces
#: (finding the basin costs a fraction), then polishes on all faces.
AREA_COARSE_ABOVE = 16000


AREA_COARSE_FACES = 8000


def pole_normalization(
    S: np.ndarray, north: int, south: int, meridian: int, weights: np.ndarray | None = None
) -> np.ndarray:
    """The Moebius transformation putting chosen vertices at the poles and on the prime meridian.

    Vertex ``north`` goes to ``(0, 0, 1)``, ``south`` to ``(0, 0, -1)`` and
    ``meridian`` to longitude 0. These fix the map up to a dilation about the
    poles, which is chosen so that half of ``weights`` (e.g. vertex areas) lies in
    each hemisphere.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    north, south, meridian : int
        Three distinct vertex indices.
    weights : (n,) float array, optional
        Default: equal weights.

    Returns
    -------
    M : (2, 2) complex array; apply it with :func:`mobius_apply_sphere`

    Examples
    --------
    >>> from conformap import gallery
    >>> S, F = gallery.icosphere(2)
    >>> M = pole_normalization(S, 5, 40, 80)
    >>> T = mobius_apply_sphere(M, S)
    >>> (T[5].round(12) + 0.0).tolist(), (T[40].round(12) + 0.0).tolist()
    ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0])
    """
    idx = [int(north), int(south), int(meridian)]
    if len(set(idx)) != 3:
        raise ValueError(f"north, south and meridian must be three different vertices, got {idx}")
    S = np.asarray(S, dtype=float)
    M1 = mobius_from_points(tuple(sphere_to_plane(S[idx])), (np.inf, 0, 1))
    s = weighted_median(np.abs(sphere_to_plane(mobius_apply_sphere(M1, S))), weights)
    if not np.isfinite(s) or s <= 0:
        s = 1.0  # degenerate weights; keep the three-point map
    return mobius_compose(np.array([[1, 0], [0, s]]), M1)


def log_area_objective(S: np.ndarray, F: np.ndarray, areas: np.ndarray) -> float:
    """Mean ``|log|`` of each triangle's share of the sphere's area over its share of the input's.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    F : (m, 3) int array
    areas : (m,) float array, the input's triangle areas

    Returns
    -------
    value : float; ``inf`` if a triangle collapsed
    """
    a = face_areas(S, F)
    with np.errstate(divide="ignore"):
        r = np.log(a / a.sum()) - np.log(areas / areas.sum())
    return float(np.mean(np.abs(r)))


def _dilation(t: float) -> np.ndarray:
    return np.array([[np.exp(t), 0], [0, 1.0]], dtype=complex)


def optimal_mobius(
    S: np.ndarray,
    objective: Callable[[np.ndarray], float],
    *,
    fix_poles: bool = False,
    gradient: Callable[[np.ndarray], np.ndarray] | None = None,
    x0: np.ndarray | None = None,
) -> tuple[np.ndarray, float, float]:
    """The Moebius transformation minimising ``objective`` of the transformed points.

    Every Moebius transformation is a rotation after an affine map
    ``z -> e^t z + b`` of the stereographic plane, so for any rotation-invariant
    objective the search runs over those three real parameters (only ``t`` with
    ``fix_poles``, which keeps 0 and infinity, i.e. both poles, in place), with
    Nelder-Mead (Brent for ``t`` alone) from the identity.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    objective : callable
        Maps transformed points ``(n, 3)`` to a float; ``inf`` or nan for forbidden ones.
    fix_poles : bool
        Only dilate about the poles.
    gradient : callable, optional
        The objective's gradient with respect to the points, ``(n, 3) -> (n, 3)``;
        then Newton's method runs on the boost vector of :func:`boost` instead of Nelder-Mead
        (with ``fix_poles``, on its length along the poles' axis instead of Brent's search: the
        brain's angle dilation 23 evaluations -> a few gradients, and no scipy.optimize to import).
    x0 : (3,) float array, optional
        Another start ``(t, Re b, Im b)``, used when it is better than the identity.

    Returns
    -------
    M : (2, 2) complex array; apply with :func:`mobius_apply_sphere`
    before, after : float
        The objective at the identity and at ``M`` (``M`` is the identity when nothing better was found).
    """
    H = sphere_to_homogeneous(np.asarray(S, dtype=float))

    def build(x: np.ndarray) -> np.ndarray:
        return _dilation(x[0]) if fix_poles else np.array([[np.exp(x[0]), x[1] + 1j * x[2]], [0, 1.0]])

    def f_matrix(M: np.ndarray) -> float:
        value = objective(homogeneous_to_sphere(H @ M.T))
        return float(value) if np.isfinite(value) else FORBIDDEN

    def f(x: np.ndarray) -> float:
        return f_matrix(build(np.atleast_1d(x)))

    before = f(np.zeros(1 if fix_poles else 3))
    # (scipy.optimize is imported where used: 0.2 s a process, which the default map never needs)
    # (fix_poles: the boosts along the poles' axis, the dilations about them; from a forbidden
    # start, a sampled triangle flipped, Newton has no slope to follow, and Brent's search goes on
    # until it finds allowed ones)
    if gradient is not None and not (fix_poles and before >= FORBIDDEN):
        M = _newton(objective, np.asarray(S, dtype=float), gradient, before, axis=POLE_AXIS if fix_poles else None)
        after = f_matrix(M)
        return (M, before, after) if after < before else (np.eye(2, dtype=complex), before, before)
    if fix_poles:
        from scipy.optimize import minimize_scalar

        res = minimize_scalar(lambda t: f(np.array([t])), bracket=(-1.0, 1.0), tol=DILATION_TOL)
        x = np.array([res.x])
    else:
        start = np.zeros(3)
        if x0 is not None and f(np.asarray(x0, dtype=float)) < before:
            start = np.asarray(x0, dtype=float)
        simplex = start + np.vstack([np.zeros(3), SIMPLEX_SIZE * np.eye(3)])
        opts = {
            "xatol": SIMPLEX_XTOL,
            "fatol": SEARCH_FTOL * abs(before),
            "maxfev": SIMPLEX_MAXFEV,
            "initial_simplex": simplex,
        }
        from scipy.optimize import minimize

        res = minimize(f, start, method="Nelder-Mead", options=opts)
        x = res.x
    after = f(x)
    if not after < before:
        return np.eye(2, dtype=complex), before, before
    return build(x), before, after


def _boost_slopes(G: np.ndarray, T: np.ndarray) -> np.ndarray:
    """The objective's derivatives along the three infinitesimal boosts at points ``T``, from its point gradient ``G``.

    The boost towards axis ``k`` moves ``p`` along ``e_k - p_k p`` (first order of :func:`boost`).
    """
    return G.sum(axis=0) - dot_rows(G, T) @ T


def _newton(objective, S: np.ndarray, gradient, before: float, axis: np.ndarray | None = None) -> np.ndarray:
    """Newton's method over boosts, each step from where the last ended; returns the Moebius matrix.

    With ``axis`` (a unit vector) only the boosts along it: the dilations keeping ``axis`` and
    ``-axis`` in place (``(0, 0, 1)``: the poles), a search of one parameter.

    Three parameters: the slopes come exactly from the point gradient (:func:`_boost_slopes`),
    the 3 x 3 Hessian from forward differences of the slopes over :data:`HESSIAN_STEP` at the
    start and BFGS updates after each step (forward differences again where a step's curvature
    is not positive), its eigenvalues taken by magnitude (a saddle or a flat direction still
    gives a descent step), then an Armijo backtracking on the objective. Stops when the Newton
    decrement or a step's gain is below :data:`NEWTON_RTOL` of the objective: a few iterations
    and tens of gradients, where a quasi-Newton method with finite-difference slopes needs
    hundreds of evaluations.
    """
    M, T, value = np.eye(2, dtype=complex), S, before
    H = g_last = taken = None
    # The search's parameters: the boost vector itself, or its length along the axis.
    basis = np.eye(3) if axis is None else np.asarray(axis, dtype=float).reshape(3, 1)
    k = basis.shape[1]

    def slopes(T: np.ndarray) -> np.ndarray:
        g = _boost_slopes(gradient(T), T)
        return g if axis is None else basis.T @ g

    for _ in range(NEWTON_MAXITER):
        g = slopes(T)
        if H is not None:  # (after a step: its BFGS update, where the curvature allows one)
            y, sk = g - g_last, taken
            Hs = H @ sk
            ys, sHs = float(y @ sk), float(sk @ Hs)
            H = H + np.outer(y, y) / ys - np.outer(Hs, Hs) / sHs if ys > 0 and sHs > 0 else None
        if H is None:
            H = np.empty((k, k))
            for j in range(k):
                Tk = boost(T, HESSIAN_STEP * basis[:, j])
                H[:, j] = (slopes(Tk) - g) / HESSIAN_STEP
        g_last = g
        w, Q = np.linalg.eigh(0.5 * (H + H.T))
        w = np.maximum(np.abs(w), 1e-8 * max(float(np.abs(w).max()), 1e-300))
        d = -Q @ ((Q.T @ g) / w)
        size = float(np.linalg.norm(d))
        if not np.isfinite(size):
            break
        if size > MAX_NEWTON_STEP:  # (a flat direction: the step stays in the model's reach)
            d *= MAX_NEWTON_STEP / size
        decrement = -float(g @ d)
        if not decrement > NEWTON_RTOL * abs(value):
            break
        t = 1.0
        while t > MIN_NEWTON_STEP:
            cand = boost(T, t * (d if axis is None else basis @ d))
            fc = objective(cand)
            if fc < value - 1e-4 * t * decrement:
                break
            t *= 0.5
        else:
            break
        gain = (value - fc) / abs(value)
        taken = t * d
        M, T, value = mobius_compose(boost_mobius(taken if axis is None else basis @ taken), M), cand, float(fc)
        if gain < NEWTON_RTOL:
            break
    return M


def area_normalization(
    S: np.ndarray, F: np.ndarray, areas: np.ndarray, *, fix_poles: bool = False
) -> tuple[np.ndarray, float, float]:
    """The Moebius transformation that best balances area, keeping the map conformal.

    Minimises :func:`log_area_objective` with :func:`optimal_mobius`.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    F : (m, 3) int array
    areas : (m,) float array, the input surface's triangle areas
    fix_poles : bool
        Only dilate about the poles.

    Returns
    -------
    M : (2, 2) complex array; apply with :func:`mobius_apply_sphere`
    before, after : float
        The objective at the identity and at ``M``.

    Examples
    --------
    >>> from conformap import gallery
    >>> S, F = gallery.icosphere(2)
    >>> A = face_areas(S, F)
    >>> M0 = np.array([[3.0, 0.5], [0, 1]])  # squeeze the sphere towards the north pole
    >>> M, before, after = area_normalization(mobius_apply_sphere(M0, S), F, A)
    >>> bool(before > 0.5 and after < 1e-3)
    True
    """
    F = np.asarray(F)
    x0 = None
    if not fix_poles:
        # Start where half the area lies on each side of the unit circle around its centre.
        c = np.asarray(S, dtype=float)[F].sum(axis=1)
        zc = sphere_to_plane(c / np.linalg.norm(c, axis=1, keepdims=True))
        ok = np.isfinite(zc)
        if ok.sum() > 3:
            w = np.asarray(areas, dtype=float)[ok]
            centre = np.sum(w * zc[ok]) / np.sum(w)
            scale = weighted_median(np.abs(zc[ok] - centre), w)
            if np.isfinite(scale) and scale > 0:
                b = -centre / scale
                x0 = np.array([-np.log(scale), b.real, b.imag])
    areas = np.asarray(areas, dtype=float)
    if len(F) > AREA_COARSE_ABOVE:
        # Coarse to fine: a fixed sample of faces finds the basin cheaply, all faces polish it.
        pick = fixed_sample(len(F), AREA_COARSE_FACES)
        # (only the sample's vertices move while searching: the same result for less work)
        verts, Fs = np.unique(F[pick], return_inverse=True)
        Fs = Fs.reshape(-1, 3)
        S_pick = np.asarray(S, dtype=float)[verts]
        M0, _, _ = optimal_mobius(S_pick, lambda T: log_area_objective(T, Fs, areas[pick]), fix_poles=fix_poles, x0=x0)
        if not fix_poles and M0[1, 0] == 0:
            x0 = np.array([np.log(abs(M0[0, 0] / M0[1, 1])), (M0[0, 1] / M0[1, 1]).real, (M0[0, 1] / M0[1, 1]).imag])
    return optimal_mobius(S, lambda T: log_area_objective(T, F, areas), fix_poles=fix_poles, x0=x0)


def direction_fit_mobius(S: np.ndarray, target: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The Moebius map whose image, turned by its best rotation, best matches the directions ``target``.

    Minimises ``sum w |M(S) R^T - target|^2`` over Moebius maps ``M`` (Newton over boosts, as
    :func:`optimal_mobius`), ``R`` the best rotation of each candidate (:func:`best_rotation`;
    the objective's point gradient then needs no derivative of ``R``: it is optimal). The
    rotation itself is left to the caller.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    target : (n, 3) float array of unit vectors
    weights : (n,) float array

    Returns
    -------
    M : (2, 2) complex array; apply with :func:`mobius_apply_sphere`
    before, after : float
        The weighted mean squared distance at the identity and at ``M``.

    Examples
    --------
    >>> from conformap import gallery
    >>> S, _ = gallery.icosphere(2)
    >>> M, before, after = direction_fit_mobius(boost(S, np.array([0.0, 0.4, 0.2])), S, np.ones(len(S)))
    >>> bool(after < 1e-12 < before)
    True
    """
    target = np.asarray(target, dtype=float)
    w = np.asarray(weights, dtype=float) / float(np.sum(weights))

    def objective(T: np.ndarray) -> float:
        R = best_rotation(T, target, w)
        return float(w @ np.sum((T @ R.T - target) ** 2, axis=1))

    def gradient(T: np.ndarray) -> np.ndarray:
        R = best_rotation(T, target, w)
        return 2.0 * w[:, None] * ((T @ R.T - target) @ R)

    return optimal_mobius(S, objective, gradient=gradient)
