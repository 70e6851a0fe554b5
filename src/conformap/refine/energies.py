"""The energies the refinement lowers: the corner-angle error with its quartic guard, the mean-error
loss, the log-area term."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from conformap._compiled import kernels as _kernels
from conformap._numeric import cross_rows, dot_rows
from conformap.backend import Backend, resolve_backend
from conformap.mesh.geometry import face_areas

#: Corner errors beyond this many radians are penalised quartically (keeps the worst corner down).
TAU = 0.2


#: Quartic guard of the last, mean-error refinement (:func:`mean_error_loss`), radians.
MEAN_TAU = 0.4


#: Smoothing of ``|e|`` at zero in :func:`mean_error_loss` (radians) and of ``|log area ratio|``
#: in :func:`log_area_energy`: below these the losses are quadratic, so their gradients are smooth.
MEAN_EPS = 1e-3


AREA_EPS = 1e-2


def _corner_terms(P: np.ndarray, F: np.ndarray):
    """Edge vectors, chord-triangle normals, twice the areas and orientation determinants."""
    cols = np.ascontiguousarray(F.T)
    p = [np.take(P, cols[k], axis=0) for k in range(3)]  # (take: about 3x faster than P[F[:, k]])
    cross = cross_rows(p[1] - p[0], p[2] - p[0])
    det = dot_rows(cross, p[0])  # = det(p0, p1, p2), from exact edge differences
    c2 = np.sqrt(dot_rows(cross, cross))
    normal = cross / np.maximum(c2, np.finfo(float).tiny)[:, None]
    return p, normal, c2, det


def angle_energy(
    P: np.ndarray,
    F: np.ndarray,
    theta0: np.ndarray,
    tau: float = TAU,
    gradient: bool = False,
    loss: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    backend: Backend | None = None,
) -> tuple[float, np.ndarray | None, np.ndarray, np.ndarray]:
    """The refinement's objective: corner-angle error of the chord triangles.

    Parameters
    ----------
    P : (n, 3) float array of unit vectors
    F : (m, 3) int array
    theta0 : (m, 3) float array
        Target corner angles (those of the input surface), radians.
    tau : float
        Errors larger than ``tau`` radians are penalised quartically.
    gradient : bool
        Also return the gradient with respect to ``P``.
    loss : callable, optional
        ``loss(e) -> (values, derivatives)`` per corner, replacing the default
        ``e^2 (1 + e^2 / tau^2)`` (e.g. a smoothed ``|e|`` to minimise the mean error itself).
    backend : Backend, optional
        Sum with its compiled kernels for this many faces (:meth:`conformap.backend.Backend.faces`)
        or with numpy; default the environment's (:func:`conformap.backend.resolve_backend`).

    Returns
    -------
    E : float
        The loss summed over corners (default ``sum e^2 (1 + e^2 / tau^2)``), ``e`` the angle error.
    G : (n, 3) float array or None
    det : (m,) float array
        ``det(p0, p1, p2)`` per face, positive for a triangle that keeps its orientation.
    area2 : (m,) float array
        Twice the area of each chord triangle.

    Examples
    --------
    >>> from conformap import gallery
    >>> from conformap.mesh.distortion import corner_angles
    >>> S, F = gallery.icosphere(1)
    >>> E, _, det, _ = angle_energy(S, F, corner_angles(S, F))
    >>> bool(E < 1e-20), bool((det > 0).all())
    (True, True)
    """
    kernels = (resolve_backend() if backend is None else backend).faces(len(F))
    spec = (0, tau, 0.0, 0.0) if loss is None else getattr(loss, "spec", None)
    if kernels is not None and spec is not None:  # the same sums, compiled (the fast extra)
        P = np.ascontiguousarray(P, dtype=float)
        G = np.zeros_like(P) if gradient else np.zeros((0, 3))
        det, c2 = np.empty(len(F)), np.empty(len(F))
        E = _kernels.angle_loss_threaded(
            kernels, P, np.ascontiguousarray(F), np.ascontiguousarray(theta0, dtype=float), spec, gradient, G, det, c2
        )
        return float(E), (G if gradient else None), det, c2
    p, normal, c2, det = _corner_terms(P, F)
    # Edge k runs from corner k to corner k + 1; corner k's angle lies between edge k and
    # the reversed edge k + 2 (the one arriving at k).
    edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]]
    values, slopes = [], []
    for k in range(3):
        e = np.arctan2(c2, -dot_rows(edges[k], edges[(k + 2) % 3])) - theta0[:, k]
        if loss is None:
            e2 = e * e
            value, de = e2 + e2 * e2 / tau**2, 2.0 * e + 4.0 * e * e2 / tau**2
        else:
            value, de = loss(e)
        values.append(float(np.sum(value)))
        slopes.append(de)
    E = float(sum(values))
    if not gradient:
        return E, None, det, c2
    # d(angle at k)/d p_(k+1) = -(n x e_k)/|e_k|^2, and the angle at k + 1 moves the same
    # edge's ends the other way: per edge, one in-plane vector weighted by the difference
    # of its two corners' slopes, added at its start and taken off at its end.
    grads = [np.zeros_like(p[0]) for _ in range(3)]
    for k in range(3):
        e = edges[k]
        g = ((slopes[k] - slopes[(k + 1) % 3]) / dot_rows(e, e))[:, None] * cross_rows(normal, e)
        grads[k] += g
        grads[(k + 1) % 3] -= g
    return E, _corner_sums(F, grads, len(P)), det, c2


def _corner_sums(F: np.ndarray, per_corner: list[np.ndarray], n: int) -> np.ndarray:
    """Sum per-corner vectors (a (m, 3) array for each of the three corners) onto the (n, 3) vertices."""
    idx = F.T.ravel()
    stacked = np.concatenate(per_corner)
    return np.stack([np.bincount(idx, stacked[:, d], n) for d in range(3)], axis=1)


def mean_error_loss(
    scale: float, tau: float = MEAN_TAU, eps: float = MEAN_EPS
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """A loss for :func:`angle_energy` aimed at the mean corner error, with a guard on the worst.

    ``scale (sqrt(e^2 + eps^2) - eps) + e^4 / tau^2``: a smoothed ``|e|`` (the measured
    mean error itself) plus the quartic penalty on large errors. With ``scale`` about
    twice the RMS error its gradient is that of ``e^2`` at typical errors, so the
    refinement's preconditioner keeps its step size.

    Parameters
    ----------
    scale : float
    tau : float
        Radians; errors beyond about ``(scale tau^2)^(1/3)`` are dominated by the quartic term.
    eps : float
        Radians; smoothing of ``|e|`` at zero.

    Returns
    -------
    loss : callable
        ``loss(e) -> (values, derivatives)``.

    Examples
    --------
    >>> import numpy as np
    >>> value, slope = mean_error_loss(0.1)(np.array([-0.05, 0.0, 0.05]))
    >>> bool(value[1] == 0 and slope[1] == 0 and value[0] == value[2] and slope[0] == -slope[2])
    True
    """

    def loss(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = np.sqrt(e * e + eps * eps)
        e3 = e * e * e
        return scale * (r - eps) + e3 * e / tau**2, scale * e / r + 4.0 * e3 / tau**2

    loss.spec = (1, tau, scale, eps)  # (the compiled kernel's form of this loss)
    return loss


def log_area_energy(
    P: np.ndarray, F: np.ndarray, share: np.ndarray, weight: float, eps: float = AREA_EPS, gradient: bool = False
) -> tuple[float, np.ndarray | None]:
    """Area distortion of the chord triangles: ``weight * sum sqrt(l^2 + eps^2) - eps``.

    ``l`` is each triangle's log area ratio, ``log(A / sum A) - log(share)``, so the sum
    is a smoothed ``m`` times the mean ``|log area ratio|`` that reports print.

    Parameters
    ----------
    P : (n, 3) float array of unit vectors
    F : (m, 3) int array
    share : (m,) float array
        Each input triangle's share of the input's area (sums to 1).
    weight, eps : float
    gradient : bool
        Also return the gradient with respect to ``P``.

    Returns
    -------
    E : float
    G : (n, 3) float array or None

    Examples
    --------
    >>> from conformap import gallery
    >>> from conformap.mesh.geometry import face_areas
    >>> S, F = gallery.icosphere(1)
    >>> a = face_areas(S, F)
    >>> E, _ = log_area_energy(S, F, a / a.sum(), 1.0)
    >>> bool(E < 1e-12)
    True
    """
    p, normal, c2, _ = _corner_terms(P, F)
    total = float(c2.sum())
    la = np.log(c2 / total) - np.log(share)
    r = np.sqrt(la * la + eps * eps)
    E = weight * float(np.sum(r - eps))
    if not gradient:
        return E, None
    w = weight * la / r  # dE / dl per face; dl = dA / A - d(sum A) / sum A
    coef = (w / c2 - w.sum() / total)[:, None]
    # d(twice the area)/d p_i = n x (p_k - p_j) for the corners i, j, k in order
    grads = [coef * cross_rows(normal, p[(k + 2) % 3] - p[(k + 1) % 3]) for k in range(3)]
    return E, _corner_sums(F, grads, len(P))


def _objective(V, F, theta0, tau, loss, area_weight, backend: Backend):
    """The energy :func:`refine_angles` descends: :func:`angle_energy`, plus :func:`log_area_energy` if weighted."""
    angles = functools.partial(angle_energy, F=F, theta0=theta0, tau=tau, loss=loss, backend=backend)
    if not area_weight:
        return angles
    share = face_areas(V, F)
    share = share / share.sum()

    def energy(P, gradient=False):
        E, G, det, area2 = angles(P, gradient=gradient)
        Ea, Ga = log_area_energy(P, F, share, area_weight, gradient=gradient)
        return E + Ea, (G + Ga if gradient else None), det, area2

    return energy
