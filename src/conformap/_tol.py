"""Numerical tolerances, in one place, each relative to the quantity it guards."""

from __future__ import annotations

import numpy as np

#: A face is degenerate when its doubled area is below this many machine
#: epsilons times its longest edge squared: then the cross product of its edges
#: is at the level of rounding and its cotangent weights are meaningless.
DEGENERATE_AREA_EPS: float = 16.0 * np.finfo(float).eps

#: Default relative residual ``||Dx - a|| / ||a||`` at which conjugate gradients stop.
CG_RTOL: float = 1e-12

#: Relative residual above which a solve is reported as failed.
SOLVE_FAIL_RTOL: float = 1e-6

#: Scores within this relative distance of the best count as tied (broken by the lowest index),
#: so a choice made by ``argmax`` does not change with rounding (a moved copy, another CPU).
TIE_RTOL: float = 1e-9
