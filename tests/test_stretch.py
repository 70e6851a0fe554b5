"""The stretch-energy step (the trade's start at every balance): bijective after every step, towards the target areas,
held vertices unmoved; and balance 1 reaching equal areas on meshes the trade alone could not."""

import numpy as np
import pytest

from _common import DATA, SHARED
from conformap import read_mesh, sphere_map
from conformap.mesh.distortion import degree, distortion_summary
from conformap.mesh.geometry import face_areas, orientation
from conformap.mesh.projection import rotation_to_south
from conformap.refine.stretch import stretch_to_area


@pytest.fixture(scope="module")
def spot():
    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, quality="fast")
    return mf.V, m.F, m.S


def _log_area(V, S, F, share=None):
    a = face_areas(V, F) if share is None else share
    b = face_areas(S, F)
    return float(np.abs(np.log(b / b.sum()) - np.log(a / a.sum())).mean())


def _bijective(S, F):
    assert np.count_nonzero(orientation(S, F) <= 0) == 0
    assert degree(S, F) == pytest.approx(1.0, abs=1e-9)
    assert np.abs(np.linalg.norm(S, axis=1) - 1).max() < 1e-12


@pytest.mark.parametrize("steps", [1, 2, 6])
def test_every_step_is_bijective_and_lowers_the_area_error(spot, steps):
    V, F, S = spot
    S2, info = stretch_to_area(F, S, face_areas(V, F), steps)
    _bijective(S2, F)
    assert info.iterations == steps and info.stopped == "iterations"
    assert _log_area(V, S2, F) < {1: 0.7, 2: 0.5, 6: 0.35}[steps] * _log_area(V, S, F)


def test_the_least_area_error_met_is_returned():
    # (a prism of 12 large triangles: every step raises the error, so the start comes back)
    V = np.array(
        [[1, 0, 1], [0, 1, 1], [-1, 0, 1], [0, -1, 1], [1, 0, -1], [0, 1, -1], [-1, 0, -1], [0, -1, -1]], float
    )
    F = np.array([[0, 1, 2], [7, 4, 0], [4, 5, 1], [5, 6, 2], [3, 2, 6], [6, 5, 4], [2, 3, 0], [0, 3, 7], [1, 0, 4],
                  [2, 1, 5], [6, 7, 3], [4, 7, 6]])  # fmt: skip
    m = sphere_map(V, F, quality="fast")
    errors = [_log_area(V, stretch_to_area(m.F, m.S, face_areas(V, m.F), k)[0], m.F) for k in range(7)]
    S6, info = stretch_to_area(m.F, m.S, face_areas(V, m.F), 6)
    _bijective(S6, m.F)
    assert _log_area(V, S6, m.F) == min(errors) and errors[info.iterations] == min(errors)


def test_held_vertices_stay_and_a_share_is_followed(spot):
    V, F, S = spot
    held = np.array([0, 100, 2000])
    share = face_areas(V, F) * np.where(V[F].mean(axis=1)[:, 0] > np.median(V[:, 0]), 4.0, 1.0)
    S2, _ = stretch_to_area(F, S, share, 6, fixed=held)
    assert np.array_equal(S2[held], S[held])
    _bijective(S2, F)
    assert _log_area(V, S2, F, share) < 0.75 * _log_area(V, S, F, share)
    assert _log_area(V, S2, F, share) < _log_area(V, S2, F)  # (the share's areas, not the surface's)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["armadillo", "elephant", "cheburashka", "homer"])
def test_balance_1_is_nearly_area_preserving_where_the_trade_alone_stalled(name):
    path = SHARED / f"{name}.obj"
    if not path.exists():
        pytest.skip(f"{path} is not here (../shared/meshes)")
    mf = read_mesh(path)
    m = sphere_map(mf.V, mf.F, balance=1.0)
    _bijective(m.S, m.F)
    d = distortion_summary(mf.V, m.S, m.F)
    a, b = face_areas(mf.V, m.F), face_areas(m.S, m.F)
    assert d["log_area_mean_abs"] <= 0.05
    assert np.mean(b / b.sum() < 0.5 * a / a.sum()) <= 0.01


def test_a_point_held_at_a_charts_infinity_stays_and_the_rest_moves(spot):
    # (a pole the gauge put exactly at (0, 0, 1): the first chart's point at infinity)
    V, F, S = spot
    S = S @ rotation_to_south(-S[10]).T
    S[10] = [0.0, 0.0, 1.0]
    S2, info = stretch_to_area(F, S, face_areas(V, F), 2, fixed=np.array([10]))
    _bijective(S2, F)
    assert np.array_equal(S2[10], [0.0, 0.0, 1.0]) and info.iterations > 0
    assert _log_area(V, S2, F) < _log_area(V, S, F)
