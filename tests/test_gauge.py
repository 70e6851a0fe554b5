"""Gauges: each fixes its part of the Moebius freedom and the rotation it leaves, and nothing undoes it."""

import numpy as np
import pytest

from _common import rotation
from conformap import MapOptions, SphereMapper, gallery
from conformap.cli._steps import step_line
from conformap.maps.gauge import (
    AngleGauge,
    AreaGauge,
    MedianGauge,
    PoleGauge,
    _rotation_about_z,
    gauge_for,
    locate_on_surface,
    south_share,
)
from conformap.maps.mobius import mobius_apply_sphere
from conformap.maps.mobius_search import SIMPLEX_XTOL
from conformap.maps.steps import StepKind
from conformap.mesh.geometry import face_areas


@pytest.fixture(scope="module")
def paper():
    V, F = gallery.tooth(3)
    mapper = SphereMapper(V, F)
    return mapper, mapper.map(method="paper")


def test_gauge_for_picks_the_strategy():
    assert isinstance(gauge_for(MapOptions(), None, None), AngleGauge)
    assert gauge_for(MapOptions(), None, None).search is False  # the conformal chain chose it
    assert gauge_for(MapOptions(method="paper", normalize="angle"), None, None).search is True
    assert isinstance(gauge_for(MapOptions(normalize="median"), None, None), MedianGauge)
    assert gauge_for(MapOptions(normalize="area"), None, None) == AreaGauge()
    pole = gauge_for(MapOptions(north=4, normalize="area"), 4, None)
    assert isinstance(pole, PoleGauge) and pole.dilation == "area" and pole.north == 4


def test_rotation_about_the_axis_keeps_the_equator():
    S, _ = gallery.icosphere(2)
    c, s = np.cos(0.7), np.sin(0.7)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    R = _rotation_about_z(S, S @ Rz.T, np.ones(len(S)))
    np.testing.assert_allclose(R, Rz, atol=1e-12)
    R = _rotation_about_z(S, S @ rotation(3).T, np.ones(len(S)))
    assert R[2, 2] == 1.0 and np.all(R[2, :2] == 0)  # never tilts, whatever the target


def test_median_gauge_recentres_a_moved_map(paper):
    mapper, m = paper
    ctx = mapper.context
    A = face_areas(ctx.V, ctx.F)
    moved = mobius_apply_sphere(np.array([[1.6, 0.3], [0, 1.0]]), m.S)
    assert abs(south_share(moved, ctx.F, A) - 0.5) > 0.05
    S, steps = MedianGauge().apply(ctx, moved, m.S)
    assert south_share(S, ctx.F, A) == pytest.approx(0.5, abs=0.01)
    assert [s.kind for s in steps] == [StepKind.MEDIAN_NORMALISATION, StepKind.ROTATION]
    assert steps[0].after["south_share"] == pytest.approx(south_share(S, ctx.F, A))
    assert MedianGauge().apply(ctx, m.S, m.S) == (m.S, [])  # the projection already chose it


# (to each search's tolerance: BFGS's gradient test, Nelder-Mead's on the parameters)
@pytest.mark.parametrize("gauge, atol", [(AngleGauge(), 1e-6), (AreaGauge(), SIMPLEX_XTOL)])
def test_free_rotation_is_fixed_by_the_paper_map(paper, gauge, atol):
    # a rotated start gives the same result: the gauge's rotation is taken from the paper's map
    mapper, m = paper
    ctx = mapper.context
    a, _ = gauge.apply(ctx, m.S, m.S)
    b, _ = gauge.apply(ctx, m.S @ rotation(5).T, m.S)
    np.testing.assert_allclose(a, b, atol=atol)


def test_pole_gauge_leaves_nothing_free(paper):
    mapper, m = paper
    ctx = mapper.context
    for dilation in ("median", "angle", "area"):
        S, steps = PoleGauge(3, 50, 70, dilation=dilation).apply(ctx, m.S, m.S)
        np.testing.assert_allclose(S[[3, 50]], [[0, 0, 1], [0, 0, -1]], atol=1e-12)
        assert abs(np.arctan2(S[70, 1], S[70, 0])) < 1e-12 and S[70, 0] > 0
        assert steps[0].detail == {"north": 3, "south": 50, "meridian": 70}
        assert not any(s.kind is StepKind.ROTATION for s in steps)


def test_locate_on_surface():
    V, F = gallery.icosphere(2)
    p = 0.2 * V[F[7, 0]] + 0.5 * V[F[7, 1]] + 0.3 * V[F[7, 2]]
    face, bary = locate_on_surface(V, F, p)
    assert face == 7
    np.testing.assert_allclose(bary, [0.2, 0.5, 0.3], atol=1e-12)
    face, bary = locate_on_surface(V, F, 1.5 * V[0])  # off the surface: the nearest point
    assert F[face][np.argmax(bary)] == 0 and bary.max() == pytest.approx(1.0)


def test_a_default_pole_on_a_chosen_one_is_an_option_error(paper):
    from conformap import OptionError

    mapper, m = paper
    south, _ = PoleGauge(3).resolve(mapper.context)
    with pytest.raises(OptionError, match="three different vertices"):
        PoleGauge(3, meridian=south).resolve(mapper.context)


def test_default_poles_do_not_depend_on_rounding():
    # A symmetric mesh has many vertices equally far from the north pole; before, rounding in a
    # moved copy chose among them (meridians 121, 136, 158, 122 for these five copies).
    from conformap import sphere_map

    V, F = gallery.icosphere(3)
    poles = {sphere_map(V @ rotation(s).T * 2.0 + 1.0, F, north=0, method="paper").poles for s in range(5)}
    assert len(poles) == 1


def test_unposed_maps_turn_towards_the_centroid_directions(monkeypatch):
    # Without poles the angle gauge takes the Moebius map towards each vertex's direction from the
    # centroid when it costs at most ORIENT_MEAN_SLACK of mean angle error: on spot (measured) the
    # orientation fit 31 -> 10 degrees and the mean 3.12 -> 2.89; with a pole, the least energy's.
    from _common import DATA
    from conformap import read_mesh
    from conformap.maps import stages

    mf = read_mesh(DATA / "spot.obj")
    mapper = SphereMapper(mf.V, mf.F)

    def fit(m):
        (step,) = [s for s in m.steps if s.kind is StepKind.ROTATION]
        return step.detail["orientation_fit_deg"]

    def gauge_line(m):
        (step,) = [s for s in m.steps if s.kind is StepKind.ANGLE_GAUGE]
        return step_line(step.to_dict())

    m = mapper.map(quality="fast")
    assert "towards the centroid directions" in gauge_line(m)
    monkeypatch.setattr(stages, "ORIENT_MEAN_SLACK", -1.0)  # never good enough: the least energy's
    least = mapper.map(quality="fast")
    monkeypatch.undo()
    assert "least angle energy" in gauge_line(least)
    assert fit(m) < 0.6 * fit(least)
    assert m.distortion()["angle_mean"] <= (1 + stages.ORIENT_MEAN_SLACK) * least.distortion()["angle_mean"]
    assert m.distortion()["flipped"] == 0
    posed = mapper.map(quality="fast", north=int(np.argmax(mf.V[:, 1])))
    assert "least angle energy" in gauge_line(posed)
