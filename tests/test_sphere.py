import numpy as np
import pytest

from _common import REFINED_ATOL, rotation
from conformap import SphereMapper, gallery, sphere_map
from conformap.cli._steps import step_lines
from conformap.maps.stages import default_puncture, puncture_rhs
from conformap.maps.steps import StepKind
from conformap.mesh.distortion import degree, flipped_faces, solid_angles
from conformap.mesh.geometry import vertex_areas
from conformap.mesh.projection import inverse_stereographic, spherical_coordinates


def test_puncture_rhs_on_the_papers_right_triangle():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]])
    a, b = puncture_rhs(V, np.array([[0, 1, 2]]), 0)
    # theta = 0, |B - A| = |C - E| = 1: a - ib = (-1 + i, 1, -i, 0)
    np.testing.assert_allclose(a, [-1, 1, 0, 0])
    np.testing.assert_allclose(b, [-1, 0, 1, 0])


def test_puncture_rhs_is_the_gradient_of_the_hat_functions():
    # Independent formula: grad phi_Q = n x (opposite edge, counter-clockwise) / (2 area).
    rng = np.random.default_rng(3)
    V = rng.normal(size=(3, 3))
    A, B, C = V
    n = np.cross(B - A, C - A)
    area2 = np.linalg.norm(n)
    n /= area2
    grads = [np.cross(n, C - B) / area2, np.cross(n, A - C) / area2, np.cross(n, B - A) / area2]
    u = (B - A) / np.linalg.norm(B - A)
    v = np.cross(n, u)  # in the plane, towards C
    assert np.dot(v, C - A) > 0
    a, b = puncture_rhs(V, np.array([[0, 1, 2]]), 0)
    np.testing.assert_allclose(a, [g @ u for g in grads], atol=1e-12)
    np.testing.assert_allclose(b, [g @ v for g in grads], atol=1e-12)
    assert abs(a.sum()) < 1e-12 and abs(b.sum()) < 1e-12


def test_inverse_stereographic_by_hand():
    S = inverse_stereographic(np.array([0, 1, 1j, -1, 1e8 + 1e8j, 2]))
    np.testing.assert_allclose(S[:4], [[0, 0, -1], [1, 0, 0], [0, 1, 0], [-1, 0, 0]], atol=1e-15)
    assert S[4, 2] > 1 - 1e-15  # far away -> north pole
    np.testing.assert_allclose(S[5], [4 / 5, 0, 3 / 5], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-15)


def test_spherical_coordinates_by_hand():
    lon, lat = spherical_coordinates(np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1], [-1, 0, 0]]))
    np.testing.assert_allclose(lon[[0, 1, 4]], [0, np.pi / 2, np.pi])
    np.testing.assert_allclose(lat, [0, 0, np.pi / 2, -np.pi / 2, 0])


@pytest.mark.parametrize("make", [gallery.tetrahedron, gallery.octahedron, gallery.icosphere, gallery.bumpy_sphere])
def test_degree_plus_one_where_the_literal_paper_gives_minus_one(make):
    V, F = make()
    mapper = SphereMapper(V, F)
    m = mapper.map()
    assert degree(m.S, m.F) == pytest.approx(1.0, abs=1e-9)
    assert flipped_faces(m.S, m.F).size == 0
    lit = mapper.map(method="paper", literal_orientation=True)
    assert degree(lit.S, lit.F) == pytest.approx(-1.0, abs=1e-9)


def test_vertices_on_the_unit_sphere():
    V, F = gallery.bumpy_sphere(4)
    m = sphere_map(V, F)
    assert np.abs(np.linalg.norm(m.S, axis=1) - 1).max() < 1e-12
    np.testing.assert_allclose(np.sin(m.lat), m.S[:, 2], atol=1e-12)


def test_octahedron_keeps_its_symmetry():
    V, F = gallery.octahedron()
    m = sphere_map(V, F, puncture=0, method="paper")  # face (+x, +y, +z)
    # the three puncture vertices land at one latitude, the other three at another
    top, bottom = m.lat[F[0]], m.lat[[1, 3, 5]]
    assert np.ptp(top) < 1e-12 and np.ptp(bottom) < 1e-12
    # (the bottom three sit on the equator, where the weighted median ties: their latitude is
    # 0 up to rounding, of either sign, so only the order is asserted)
    assert top[0] > bottom[0] + 1.0


def test_round_sphere_maps_to_itself_up_to_a_rotation():
    V, F = gallery.icosphere(4)
    m = sphere_map(V, F, method="paper")
    # best rotation (Kabsch) from V to S
    U, _, Wt = np.linalg.svd(m.S.T @ V)
    R = U @ np.diag([1, 1, np.linalg.det(U @ Wt)]) @ Wt
    assert np.abs(V @ R.T - m.S).max() < 0.05


def test_angle_error_converges_at_first_order_on_the_sphere():
    # The literal method's error sits around the puncture and shrinks like the edge length.
    err = [sphere_map(*gallery.icosphere(k), method="paper").distortion()["angle_mean"] for k in (3, 4, 5)]
    assert err[2] < 1.5
    assert err[0] / err[1] > 1.6 and err[1] / err[2] > 1.6


def test_puncture_goes_to_the_north_pole():
    V, F = gallery.bumpy_sphere(3)
    face = 123
    m = sphere_map(V, F, puncture=face, method="paper")
    a, b, c = m.S[F[face]]
    north = np.array([0, 0, 1.0])
    # the pole is inside the image of the punctured triangle
    for p, q in ((a, b), (b, c), (c, a)):
        assert np.dot(north, np.cross(p, q)) > 0
    assert m.puncture_face == face
    np.testing.assert_allclose(m.puncture_point, V[F[face]].mean(0))


def test_scale_puts_half_the_area_in_each_hemisphere():
    V, F = gallery.ellipsoid((1.0, 0.6, 0.3), 4)
    m = sphere_map(V, F, normalize="median")
    w = vertex_areas(V, F)
    south = w[m.S[:, 2] < 0].sum() / w.sum()
    assert abs(south - 0.5) < 2 * w.max() / w.sum()


def test_vertex_order_is_kept():
    V, F = gallery.bumpy_sphere(3)
    perm = np.random.default_rng(0).permutation(len(V))
    inv = np.argsort(perm)
    V2, F2 = V[perm], inv[F]  # same surface, vertices renumbered
    m, m2 = sphere_map(V, F, puncture=7, method="paper"), sphere_map(V2, F2, puncture=7, method="paper")
    np.testing.assert_allclose(m2.S, m.S[perm], atol=1e-10)
    assert default_puncture(V, F) == default_puncture(V2, F2)


def test_a_moved_surface_gives_the_moved_sphere():
    # The paper's map is intrinsic (no rotation chosen); the default map is oriented like the
    # surface (directions from the centroid), so it turns with it and ignores scale and shift.
    V, F = gallery.bumpy_sphere(3)
    R = rotation(1)
    for method, turn, tol in (("paper", np.eye(3), 1e-9), ("conformal", R, REFINED_ATOL)):
        m = sphere_map(V, F, method=method)
        m2 = sphere_map(V @ R.T * 3.0 + [1, 2, 3], F, method=method)
        assert m2.puncture_face == m.puncture_face
        np.testing.assert_allclose(m2.S, m.S @ turn.T, atol=tol)


def test_the_default_map_is_oriented_like_the_surface():
    # An elongated, bumpy surface: its tip along +z maps to the north, and each vertex lands
    # near its direction from the centroid.
    V, F = gallery.bumpy_sphere(3)
    V = V * [0.6, 0.8, 1.5]
    m = sphere_map(V, F)
    top = np.argmax(V[:, 2])
    assert m.S[top, 2] > np.cos(np.radians(10))
    fit = next(s for s in m.steps if s.kind is StepKind.ROTATION).detail["orientation_fit_deg"]
    assert 0 < fit < 15
    assert "orientation: rotated" in " ".join(step_lines(m.to_dict()["steps"]))


def test_inward_faces_are_handled_and_said():
    V, F = gallery.bumpy_sphere(3)
    for method, tol in (("paper", 1e-10), ("conformal", REFINED_ATOL)):
        out = sphere_map(V, F, puncture=5, method=method)
        inw = sphere_map(V, F[:, ::-1], puncture=5, method=method)
        assert inw.inward and not out.inward
        np.testing.assert_array_equal(inw.F, F[:, ::-1][:, [0, 2, 1]])
        assert degree(inw.S, inw.F) == pytest.approx(1.0, abs=1e-9)
        assert solid_angles(inw.S, F[:, ::-1]).sum() == pytest.approx(-4 * np.pi)  # on the user's faces
        # same map up to a rotation about the polar axis (the triangle's corners are labelled differently)
        np.testing.assert_allclose(inw.lat, out.lat, atol=tol)
        assert "inward" in inw.to_dict()["orientation"]


def test_one_factorisation_serves_several_punctures():
    V, F = gallery.bumpy_sphere(3)
    mapper = SphereMapper(V, F)
    maps = [mapper.map(p) for p in (0, 50, 500)]
    assert all(m.distortion()["flipped"] == 0 for m in maps)
    assert not np.allclose(maps[0].S, maps[1].S)


def test_bad_puncture_and_method():
    V, F = gallery.octahedron()
    with pytest.raises(ValueError, match="puncture face 8 is out of range: the mesh has 8 faces"):
        sphere_map(V, F, puncture=8)
    with pytest.raises(ValueError, match="unknown method"):
        sphere_map(V, F, method="magic")


def test_input_arrays_are_not_modified():
    V, F = gallery.bumpy_sphere(2)
    V0, F0 = V.copy(), F.copy()
    sphere_map(V, F[:, ::-1])
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)


def test_result_reports_diagnostics():
    V, F = gallery.icosphere(2)
    d = sphere_map(V, F, solver="cg").to_dict()
    assert d["solver"]["method"] == "cg" and min(d["solver"]["iterations"]) > 0
    assert max(d["solver"]["relative_residuals"]) < 1e-11
    assert {"validate", "laplacian", "factor", "solve", "project", "total"} <= set(d["timings"])


def test_chosen_north_pole_lands_on_the_pole():
    V, F = gallery.ellipsoid((2.0, 1.0, 0.7), 4)
    north = int(np.argmax(V[:, 0]))
    m = sphere_map(V, F, north=north)
    n, s, mer = m.poles
    assert n == north
    np.testing.assert_allclose(m.S[north], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(m.S[s], [0, 0, -1], atol=1e-12)
    assert abs(m.lon[mer]) < 1e-12 and m.S[mer, 0] > 0
    # the default south pole is the far tip, the meridian vertex a tip of the middle axis
    assert s == int(np.argmin(V[:, 0]))
    assert abs(V[mer, 1]) == pytest.approx(1.0)
    d = m.distortion()
    assert d["flipped"] == 0 and d["degree"] == pytest.approx(1.0)
    assert np.abs(np.linalg.norm(m.S, axis=1) - 1).max() < 1e-12


def test_same_poles_same_coordinates_for_a_moved_copy():
    V, F = gallery.bumpy_sphere(3)
    a = sphere_map(V, F, north=10)
    b = sphere_map(V @ rotation(2).T * 0.1 - 5.0, F, north=10)
    assert a.poles == b.poles
    # (refined maps: equal to the refinement's stopping tolerance, not to rounding)
    np.testing.assert_allclose(b.S, a.S, atol=REFINED_ATOL)
    off_pole = np.setdiff1d(np.arange(len(V)), a.poles[:2])  # longitude is undefined at the poles
    np.testing.assert_allclose(b.lon[off_pole], a.lon[off_pole], atol=REFINED_ATOL)
    np.testing.assert_allclose(b.lat, a.lat, atol=REFINED_ATOL)
    p, q = (
        sphere_map(V, F, north=10, method="paper"),
        sphere_map(V @ rotation(2).T * 0.1 - 5.0, F, north=10, method="paper"),
    )
    np.testing.assert_allclose(q.S, p.S, atol=1e-8)  # without refinement: equal to rounding


def test_explicit_poles_and_their_errors():
    V, F = gallery.bumpy_sphere(2)
    m = sphere_map(V, F, north=3, south=7, meridian=11)
    assert m.poles == (3, 7, 11)
    np.testing.assert_allclose(m.S[[3, 7]], [[0, 0, 1], [0, 0, -1]], atol=1e-12)
    with pytest.raises(ValueError, match="north vertex 9999 is out of range"):
        sphere_map(V, F, north=9999)
    with pytest.raises(ValueError, match="three different vertices"):
        sphere_map(V, F, north=3, south=3)
    with pytest.raises(ValueError, match="need a north pole"):
        sphere_map(V, F, south=3)


@pytest.mark.parametrize("kw", [{"method": "paper", "normalize": "angle"}, {"method": "paper"}, {}, {"north": 3}])
def test_planar_coordinates_follow_the_sphere_points(kw):
    V, F = gallery.bumpy_sphere(3)
    m = sphere_map(V, F, **kw)
    ok = np.isfinite(m.z)
    np.testing.assert_allclose(inverse_stereographic(m.z[ok]), m.S[ok], atol=1e-12)


@pytest.mark.parametrize("power", [530, -330, 1000, -1000])
def test_extreme_scales_give_the_same_map(power):
    # 2^530 ~ 3.5e159, 2^-330 ~ 4.6e-100, 2^+-1000 ~ 1e+-301: squares over- or underflow there,
    # which made a valid mesh "degenerate"; a power of two changes no digit, so the map is the same.
    V, F = gallery.bumpy_sphere(3)
    m = sphere_map(V, F, quality="fast")
    big = sphere_map(np.ldexp(V, power), F, quality="fast")
    np.testing.assert_array_equal(big.S, m.S)
    d = big.distortion()
    assert d["flipped"] == 0 and d["angle_mean"] == m.distortion()["angle_mean"]


def test_a_scale_of_1e300_maps_and_reports_no_warning():
    import warnings

    V, F = gallery.bumpy_sphere(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning (overflow) would fail the test
        m = sphere_map(V * 1e300, F, quality="fast")
        d = m.distortion()
    ref = sphere_map(V, F, quality="fast").distortion()
    assert d["flipped"] == 0 and d["angle_mean"] == pytest.approx(ref["angle_mean"], rel=0.01)


@pytest.mark.parametrize("laid_out", [False, True])
def test_a_failed_solve_names_the_needle_triangle(monkeypatch, laid_out):
    # A vertex pushed onto the far edge of its fan leaves a 1e-14 sliver: valid to the checks, but its
    # cotangent weights break every solver (residual 2e-4 with SuperLU and with CHOLMOD); the error
    # names the triangle instead of suggesting the other solver (by the input's number, also when
    # the mesh is mapped renumbered: the layout forced)
    import conformap.mesh.ordering as ordering
    from conformap import SolverError, validate
    from conformap.mesh.geometry import shape_quality

    if laid_out:
        monkeypatch.setattr(ordering, "LAYOUT_MIN_FACES", 0)
        monkeypatch.setattr(ordering, "LAYOUT_SHARE", 1.01)

    V, F = gallery.icosphere(2)
    face = int(np.flatnonzero(np.any(F == 0, axis=1))[0])
    a, b = (int(x) for x in F[face] if x != 0)
    W = V.copy()
    W[0] = 0.5 * (V[a] + V[b]) + 1e-14 * (V[0] - 0.5 * (V[a] + V[b]))  # face `face` becomes a sliver
    assert validate(W, F).valid
    thin = int(np.argmin(shape_quality(W, F)))
    with pytest.raises(SolverError, match=rf"needle or sliver triangles .* faces {thin}\b"):
        sphere_map(W, F, quality="fast")


def test_maps_of_one_mapper_in_threads_at_once_are_the_maps_made_one_by_one():
    # the maps' factorisations (the correction's, the preconditioner's) share the mapper's CHOLMOD
    # analysis and take turns in it: maps made at once in threads must not solve with another's matrix
    import threading

    mapper = SphereMapper(*gallery.bumpy_sphere(3))
    faces = (0, 100, 200, 300)
    alone = [mapper.map(puncture=f, quality="fast").S for f in faces]
    together: dict[int, np.ndarray] = {}

    def run(f: int) -> None:
        together[f] = mapper.map(puncture=f, quality="fast").S

    threads = [threading.Thread(target=run, args=(f,)) for f in faces]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for f, S in zip(faces, alone, strict=True):
        np.testing.assert_array_equal(together[f], S)
