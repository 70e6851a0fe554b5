import numpy as np
import pytest

from _common import rotation
from conformap import gallery
from conformap.maps.mobius import (
    mobius_apply,
    mobius_apply_sphere,
    mobius_compose,
    mobius_from_points,
    mobius_inverse,
    rotation_mobius,
)
from conformap.mesh.distortion import angle_distortion, degree, flipped_faces, log_area_ratio
from conformap.mesh.projection import (
    homogeneous_to_sphere,
    inverse_stereographic,
    sphere_to_homogeneous,
    sphere_to_plane,
)

M1 = np.array([[1 + 2j, 0.5], [0.3j, 2 - 1j]])
M2 = np.array([[0.2, 1], [-1, 3j]])


def points(n=50, seed=0):
    r = np.random.default_rng(seed)
    return r.normal(size=n) + 1j * r.normal(size=n)


def test_compose_is_apply_in_sequence():
    z = points()
    np.testing.assert_allclose(mobius_apply(mobius_compose(M1, M2), z), mobius_apply(M1, mobius_apply(M2, z)))


def test_inverse_undoes():
    z = points()
    np.testing.assert_allclose(mobius_apply(mobius_inverse(M1), mobius_apply(M1, z)), z, atol=1e-12)
    I = mobius_compose(M1, mobius_inverse(M1))
    np.testing.assert_allclose(I / I[0, 0], np.eye(2), atol=1e-14)


@pytest.mark.parametrize(
    "z, w",
    [
        ((1, 1j, -1), (0, 1, np.inf)),
        ((np.inf, 0, 1), (2, 3j, -4)),
        ((0, np.inf, 5 + 1j), (np.inf, 0, 1)),
        ((0.1, 0.2, 0.3), (7, 8, 9)),
    ],
)
def test_three_points_to_three(z, w):
    M = mobius_from_points(z, w)
    got = mobius_apply(M, np.array(z, dtype=complex))
    for g, e in zip(got, w, strict=True):
        if np.isinf(e):
            assert np.isinf(g)
        else:
            assert abs(g - e) < 1e-12 * max(1, abs(e))


def test_bad_input():
    with pytest.raises(ValueError, match="must be distinct"):
        mobius_from_points((1, 1, 2), (0, 1, 2))
    with pytest.raises(ValueError, match="must be distinct"):
        mobius_from_points((1, 2, 3), (np.inf, 1, np.inf))
    with pytest.raises(ValueError, match="singular"):
        mobius_apply(np.array([[1, 2], [2, 4]]), 1.0)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        mobius_apply(np.eye(3), 1.0)


def test_homogeneous_round_trip_is_exact_at_the_poles():
    S, _ = gallery.icosphere(3)
    S = np.concatenate([S, [[0, 0, 1.0], [0, 0, -1.0]]])
    np.testing.assert_allclose(homogeneous_to_sphere(sphere_to_homogeneous(S)), S, atol=1e-15)


def test_sphere_action_matches_plane_action():
    z = points()
    np.testing.assert_allclose(
        mobius_apply_sphere(M1, inverse_stereographic(z)), inverse_stereographic(mobius_apply(M1, z)), atol=1e-12
    )


def _half_turn(axis) -> np.ndarray:
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return 2.0 * np.outer(u, u) - np.eye(3)


@pytest.mark.parametrize(
    "R",
    [
        rotation(4),
        np.eye(3),
        *(_half_turn(a) for a in np.eye(3)),
        _half_turn([1.0, 2.0, -0.5]),
        _half_turn([1.0, 1e-9, 0.0]),
        rotation(7) @ _half_turn([0.0, 1.0, 1.0]),
    ],
    ids=["random", "identity", "half-x", "half-y", "half-z", "half-oblique", "half-near-x", "composed"],
)
def test_rotation_matrix_round_trip(R):
    # (the closed form takes the quaternion from its largest component: every branch is here)
    S, _ = gallery.icosphere(2)
    M = rotation_mobius(R)
    np.testing.assert_allclose(mobius_apply_sphere(M, S), S @ R.T, atol=1e-12)
    assert abs(M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0] - 1) < 1e-12  # in SU(2)
    with pytest.raises(ValueError, match="rotation"):
        rotation_mobius(-R)


def test_moebius_keeps_a_fine_mesh_bijective_and_conformal():
    S, F = gallery.icosphere(5)
    M = mobius_from_points((0, 1, np.inf), (0, 1.5 + 0.5j, np.inf))  # a dilation and twist about the poles
    T = mobius_apply_sphere(M, S)
    assert np.abs(np.linalg.norm(T, axis=1) - 1).max() < 1e-15
    assert degree(T, F) == pytest.approx(1.0) and flipped_faces(T, F).size == 0
    # angles of small triangles are kept up to the mesh resolution, areas are not
    assert angle_distortion(S, T, F).mean() < 0.5
    assert np.abs(log_area_ratio(S, T, F)).mean() > 0.2


def test_sphere_to_plane_inverts_the_projection():
    z = np.concatenate([points(), [0, 1e-9, 1e9 + 1j]])
    np.testing.assert_allclose(sphere_to_plane(inverse_stereographic(z)), z, rtol=1e-12, atol=1e-20)
    assert np.isinf(sphere_to_plane(np.array([[0, 0, 1.0]]))[0])


def test_area_normalisation_reaches_the_optimum_of_a_multistart_search():
    from scipy.optimize import minimize

    from _common import DATA
    from conformap import read_mesh, sphere_map
    from conformap.maps.mobius import boost
    from conformap.maps.mobius_search import area_normalization, log_area_objective
    from conformap.mesh.geometry import face_areas
    from conformap.mesh.projection import homogeneous_to_sphere, sphere_to_homogeneous

    mf = read_mesh(DATA / "spot.obj")
    # (the default map, pushed off: it comes near the area balance itself, 2.19 against 2.15)
    S, F, A = boost(sphere_map(mf.V, mf.F).S, np.array([0.0, 0.6, 0.6])), mf.F, face_areas(mf.V, mf.F)
    _, before, after = area_normalization(S, F, A)
    H = sphere_to_homogeneous(S)

    def f(x):
        M = np.array([[np.exp(x[0]), x[1] + 1j * x[2]], [0, 1.0]])
        return log_area_objective(homogeneous_to_sphere(H @ M.T), F, A)

    best = min(minimize(f, x0, method="Powell").fun for x0 in ([0, 0, 0], [1, 0.5, 0], [-1, 0, 0.5]))
    assert after < 0.8 * before
    assert after <= best + 1e-4


@pytest.mark.parametrize("v", [(0.0, 0.0, 1.0), (0.0, 0.0, -2.0), (1.0, 0.3, -0.2), (0.5, -3.0, 1.0)])
def test_boost_is_its_moebius_matrix(v):
    from conformap.maps.mobius import boost, boost_mobius

    rng = np.random.default_rng(4)
    S = rng.normal(size=(500, 3))
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    v = np.array(v)
    T = boost(S, v)
    np.testing.assert_allclose(T, mobius_apply_sphere(boost_mobius(v), S), atol=1e-12)
    u = v / np.linalg.norm(v)
    np.testing.assert_allclose(boost(np.stack([u, -u]), v), np.stack([u, -u]), atol=1e-12)  # the axis stays
    assert np.all(T @ u >= S @ u - 1e-12)  # every point moves towards v


def test_angle_gauge_search_finds_a_far_boost():
    # a conformal map pushed far off: Newton over the boost finds its way back (several capped steps)
    from conformap.maps.mobius import boost
    from conformap.maps.mobius_search import optimal_mobius
    from conformap.mesh.distortion import corner_angles
    from conformap.refine.energies import angle_energy

    S, F = gallery.icosphere(3)
    th = corner_angles(S, F)
    T = boost(S, np.array([1.5, -0.5, 0.8]))

    def objective(P):
        return angle_energy(P, F, th)[0]

    def gradient(P):
        return angle_energy(P, F, th, gradient=True)[1]

    M, before, after = optimal_mobius(T, objective, gradient=gradient)
    assert after < 1e-3 * before
    assert angle_energy(mobius_apply_sphere(M, T), F, th)[0] == pytest.approx(after, rel=1e-9)
