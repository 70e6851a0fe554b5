"""Small numerical helpers shared by several stages."""

from __future__ import annotations

import numpy as np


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
