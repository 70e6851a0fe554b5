"""The last stage of a sphere map with ``balance`` above 0: angle traded for area
(:func:`conformap.refine.trade_angle_for_area`), the gauge's choice kept.

A Moebius gauge chosen after the trade would undo its areas, so the gauge comes first and the
trade keeps what it fixed: chosen poles stay where they are (the north pole vertex, or the
triangle holding the north point, and the south pole do not move) and the meridian is turned
back to longitude 0; without poles, the orientation is fitted again as the gauge fitted it.
"""

from __future__ import annotations

import time

import numpy as np

from conformap.maps.gauge import MedianGauge, PoleGauge, _rotated
from conformap.maps.steps import Step, StepKind
from conformap.mesh.distortion import flipped_faces, length_error
from conformap.refine.tradeoff import trade_angle_for_area

__all__ = ["balance_stage"]


def _figures(ctx, S: np.ndarray) -> dict[str, float]:
    return {
        "log_area_mean_abs": ctx.log_area_mean(S),
        "angle_mean_deg": ctx.angle_mean(S),
        "length_error": length_error(ctx.V, S, ctx.F),
    }


def _meridian_back(S: np.ndarray, meridian: int) -> np.ndarray:
    """``S`` turned about the polar axis so that ``meridian`` is at longitude 0."""
    phi = np.arctan2(S[meridian, 1], S[meridian, 0])
    c, s = np.cos(phi), np.sin(phi)
    return S @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def balance_stage(
    ctx, S: np.ndarray, balance: float, iterations: int, gauge, density: np.ndarray | None = None
) -> tuple[np.ndarray, list[Step]]:
    """Trade angle for area at ``balance`` for up to ``iterations`` Gauss-Newton steps, keeping
    ``gauge``'s poles or orientation, the areas in proportion to ``density`` (per vertex of the
    context, or uniform). A map that still has flipped triangles is left as it is."""
    if balance == 0:
        return S, []
    if flipped_faces(S, ctx.F).size:
        return S, [Step(StepKind.BALANCE_SKIPPED, detail={"balance": balance})]
    before = _figures(ctx, S)
    fixed = None
    if isinstance(gauge, PoleGauge):
        north = [gauge.north] if gauge.point is None else list(ctx.F[gauge.point[0]])
        fixed = np.array([*north, gauge.south])
    factor = None if ctx.solver is None else ctx.solver.factor
    kw = {"fixed": fixed, "density": density, "iterations": iterations, "pattern": ctx.pattern, "factor": factor}
    T, info = trade_angle_for_area(ctx.V, ctx.F, S, balance, backend=ctx.backend, **kw)
    t0 = time.perf_counter()
    if isinstance(gauge, PoleGauge):
        T = _meridian_back(T, gauge.meridian)
    else:
        T, _ = _rotated(ctx, T, about_z=isinstance(gauge, MedianGauge))
    after = _figures(ctx, T)
    # (where the start is already nearly authalic, the det-based areas the descent evens can part
    # from the chord areas the reports measure: a trade that leaves more area error is not kept)
    kept = after["log_area_mean_abs"] < before["log_area_mean_abs"] or density is not None
    seconds = info.seconds + time.perf_counter() - t0
    step = Step(
        StepKind.BALANCE,
        seconds,
        before,
        after,
        kept=kept,
        iterations=info.iterations,
        stopped=info.stopped,
        detail={"balance": balance},
        info=info,
    )
    return (T if kept else S), [step]
