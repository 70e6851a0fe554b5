import warnings

import numpy as np
import pytest

from conformap import gallery
from conformap.mesh.distortion import (
    angle_distortion,
    corner_angles,
    degree,
    distortion_summary,
    flipped_faces,
    log_area_ratio,
    solid_angles,
)


def test_octant_triangle_has_solid_angle_pi_over_2():
    S = np.eye(3)
    assert solid_angles(S, np.array([[0, 1, 2]]))[0] == pytest.approx(np.pi / 2)
    assert solid_angles(S, np.array([[0, 2, 1]]))[0] == pytest.approx(-np.pi / 2)


def test_degree_of_identity_and_mirror():
    V, F = gallery.icosphere(2)
    assert degree(V, F) == pytest.approx(1.0, abs=1e-12)
    assert degree(V * [1, 1, -1], F) == pytest.approx(-1.0, abs=1e-12)
    assert flipped_faces(V * [1, 1, -1], F).size == len(F)


def test_flipped_faces_finds_a_folded_vertex():
    V, F = gallery.icosphere(2)
    S = V.copy()
    # push vertex 0 past one of its neighbours: part of its fan folds over
    nbr = [v for v in F[np.any(F == 0, axis=1)].ravel() if v != 0][0]
    S[0] = 2.0 * S[nbr] - S[0]
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    bad = flipped_faces(S, F)
    assert 0 < bad.size and np.all(np.any(F[bad] == 0, axis=1))


def test_corner_angles_sum_to_pi():
    V, F = gallery.bumpy_sphere(2)
    np.testing.assert_allclose(corner_angles(V, F).sum(1), np.pi, atol=1e-12)


def test_similarity_has_no_distortion():
    V, F = gallery.bumpy_sphere(2)
    W = V * 2.5
    assert angle_distortion(V, W, F).max() < 1e-10
    assert np.abs(log_area_ratio(V, W, F)).max() < 1e-12


def test_summary_measures_a_known_stretch():
    V, F = gallery.icosphere(3)
    W = V * [2.0, 1.0, 1.0]
    s = distortion_summary(W, V, F)
    assert s["degree"] == pytest.approx(1.0)
    assert s["flipped"] == 0
    assert 1.0 < s["angle_mean"] < 30.0 and s["angle_max"] >= s["angle_p99"] >= s["angle_mean"]
    assert s["log_area_mean_abs"] > 0.01
    assert s["max_radius_error"] < 1e-15


def test_coverage_and_flipped_area_of_a_folded_map():
    from conformap.mesh.distortion import coverage, solid_angles
    from conformap.mesh.geometry import orientation

    V, F = gallery.icosphere(2)
    S = V.copy()
    ring = np.unique(F[np.any(F == 0, axis=1)])
    r = ring[ring != 0][0]
    far = S[r] + 1.5 * (S[r] - S[0])  # vertex 0 pushed past a neighbour: part of its fan turns over
    S[0] = far / np.linalg.norm(far)
    omega = solid_angles(S, F)
    covered, flipped = coverage(omega, orientation(S, F) <= 0)
    assert covered == 1.0  # degree +1 still: every point covered
    assert flipped == pytest.approx(np.abs(omega[omega <= 0]).sum() / (4 * np.pi)) and flipped > 0
    collapsed = np.zeros_like(V)
    collapsed[:, 2] = 1.0  # everything on one point: degree 0, nothing covered
    assert coverage(solid_angles(collapsed, F), orientation(collapsed, F) <= 0) == (0.0, 0.0)


def test_summary_of_a_map_with_collapsed_triangles_says_inf_without_a_warning():
    V, F = gallery.icosphere(2)
    S = V.copy()
    S[F[:3, 1]] = S[F[:3, 0]]  # three image triangles collapse to a segment: their log area ratio is -inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (numpy's percentile interpolated inf - inf: NaN and a warning)
        s = distortion_summary(V, S, F)
    assert s["log_area_p99_abs"] == np.inf and s["log_area_mean_abs"] == np.inf
    assert not np.isnan(s["angle_p99"])


def test_summary_figures_are_those_of_the_per_face_functions():
    # the summary's one pass of corner products a mesh: the angles exactly angle_distortion's, the
    # area figures log_area_ratio's to rounding, a collapsed image triangle (-inf) among them
    from conformap.mesh.geometry import unit_scale

    V, F = gallery.bumpy_sphere(3)
    V = 1e3 * V
    S = V / np.linalg.norm(V, axis=1, keepdims=True) + 0.01 * np.random.default_rng(3).normal(size=V.shape)
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    S[F[7, 1]] = S[F[7, 0]]
    d = distortion_summary(V, S, F)
    a, la = angle_distortion(unit_scale(V), S, F), np.abs(log_area_ratio(unit_scale(V), S, F))
    assert np.isinf(la).sum() >= 1
    assert (d["angle_mean"], d["angle_max"]) == (float(a.mean()), float(a.max()))
    assert d["log_area_mean_abs"] == np.inf == float(la.mean())
    finite = distortion_summary(V, V / np.linalg.norm(V, axis=1, keepdims=True), F)
    la = np.abs(log_area_ratio(unit_scale(V), V / np.linalg.norm(V, axis=1, keepdims=True), F))
    assert finite["log_area_mean_abs"] == pytest.approx(float(la.mean()), rel=1e-12)
    assert finite["log_area_p99_abs"] == pytest.approx(float(np.percentile(la, 99)), rel=1e-12)


def test_length_error_is_the_mean_relative_edge_error_at_equal_area():
    from conformap import sphere_map
    from conformap.mesh.distortion import distortion_summary, length_error, log_area_ratio
    from conformap.mesh.geometry import face_areas

    V, F = gallery.bumpy_sphere(3)
    m = sphere_map(V, F, quality="fast")
    nxt = np.roll(m.F, -1, axis=1)
    lv = np.linalg.norm(V[nxt] - V[m.F], axis=2)
    ls = np.linalg.norm(m.S[nxt] - m.S[m.F], axis=2)
    scale = np.sqrt(face_areas(V, m.F).sum() / face_areas(m.S, m.F).sum())
    d = distortion_summary(V, m.S, m.F)
    assert d["length_error"] == pytest.approx(np.abs(scale * ls / lv - 1).mean(), rel=1e-9)
    assert d["log_area_std_abs"] == pytest.approx(np.abs(log_area_ratio(V, m.S, m.F)).std(), rel=1e-9)
    assert length_error(V, 7.0 * V, F) < 1e-12 < length_error(V, V * [1, 1, 2], F)  # (scale alone is no error)
