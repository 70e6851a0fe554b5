"""Small numerical helpers shared by several stages."""

from __future__ import annotations

import numpy as np

from conformap import _tol


def weighted_median(values: np.ndarray, weights: np.ndarray | None = None) -> float:
    """The smallest value at which the cumulative weight reaches half the total.

    Parameters
    ----------
    values : (n,) float array (``inf`` allowed)
    weights : (n,) non-negative float array, optional (default: equal)

    Returns
    -------
    float

    Examples
    --------
    >>> weighted_median(np.array([3.0, 1.0, 2.0]), np.array([1.0, 1.0, 5.0]))
    2.0
    """
    values = np.asarray(values, dtype=float)
    w = np.ones(len(values)) if weights is None else np.asarray(weights, dtype=float)
    order = np.argsort(values)
    cw = np.cumsum(w[order])
    return float(values[order][np.searchsorted(cw, 0.5 * cw[-1])])


def first_best(score: np.ndarray, rank: np.ndarray | None = None) -> int:
    """The lowest index whose score ties the largest to :data:`~conformap._tol.TIE_RTOL`.

    Symmetric meshes have many equal scores, which rounding (a moved copy, another CPU)
    orders differently: an exact ``argmax`` would then choose another face or vertex.
    With ``rank`` (an int per index) the tie goes to the index of the lowest rank instead
    (the input's numbering of elements that are scored in another order).

    Examples
    --------
    >>> first_best(np.array([1.0, 3.0, 3.0 * (1 - 1e-12), 2.0])), first_best(np.array([1.0, 3.0 * (1 - 1e-12), 3.0]))
    (1, 1)
    >>> first_best(np.array([1.0, 3.0, 3.0, 2.0]), rank=np.array([0, 3, 1, 2]))
    2
    """
    score = np.asarray(score, dtype=float)
    tied = np.flatnonzero(score >= score.max() * (1.0 - _tol.TIE_RTOL))
    return int(tied[0] if rank is None else tied[np.argmin(np.asarray(rank)[tied])])


def inverse_permutation(order: np.ndarray) -> np.ndarray:
    """``rank`` with ``rank[order[k]] = k`` for a permutation ``order`` of ``range(len(order))``.

    Examples
    --------
    >>> inverse_permutation(np.array([2, 0, 1])).tolist()
    [1, 2, 0]
    """
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return rank


def fixed_sample(m: int, k: int) -> np.ndarray:
    """``k`` of ``range(m)``, sorted, the same on every call (seed 0): a cheap, reproducible subset."""
    return np.sort(np.random.default_rng(0).choice(m, k, replace=False))


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (m, 3) arrays; several times faster than ``np.cross`` on these shapes."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def dot_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (m, 3) arrays."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def tangent_frame(N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors at right angles to each unit row of ``N`` (n, 3) and to each other, ``(e1, e2)``
    with ``e1 x e2 = N``: ``e1`` from ``N x`` the x axis, or the y axis where ``N`` is near x."""
    helper = np.where(np.abs(N[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = cross_rows(N, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, cross_rows(N, e1)


def as_float64(x) -> np.ndarray:
    """``x`` as float64, for values read from a file.

    A float32 file can hold signalling NaNs, and widening them raises numpy's invalid flag
    (a RuntimeWarning on stderr): they are NaN all the same, and the checks name them.
    """
    with np.errstate(invalid="ignore"):
        return np.asarray(x, dtype=np.float64)
