"""The nested-dissection elimination order (conformap.mesh.ordering) and its use by the map."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from conformap import gallery, sphere_map
from conformap.linalg.laplacian import LowerPattern, cotangent_laplacian
from conformap.mesh.distortion import angle_distortion, degree, flipped_faces
from conformap.mesh.ordering import geometric_nested_dissection


def _order(V, F, **kw):
    P = LowerPattern(F, len(V))
    return geometric_nested_dissection(V, P.indptr, P.indices, **kw)


def _fill(A: sp.spmatrix, order: np.ndarray) -> int:
    """Entries of the Cholesky factor of ``A`` eliminated in ``order`` (SuperLU, no reordering)."""
    B = sp.csc_matrix(A)[order][:, order]
    lu = spla.splu(B, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return int(lu.L.nnz)


@pytest.mark.parametrize(
    "mesh", [gallery.icosphere(4), gallery.bumpy_sphere(3), gallery.tetrahedron(), gallery.pycortex_brain()]
)
def test_the_order_is_a_permutation(mesh):
    V, F = mesh
    for leaf in (1, 8, 64):
        order = _order(V, F, leaf=leaf)
        assert order.shape == (len(V),) and np.array_equal(np.sort(order), np.arange(len(V)))


def test_points_that_cannot_be_cut_still_give_a_permutation():
    V, F = gallery.icosphere(2)
    order = _order(np.zeros_like(V), F, leaf=4)  # (every part all on one side of its cut)
    assert np.array_equal(np.sort(order), np.arange(len(V)))


def test_the_order_reduces_the_fill_of_the_cholesky_factor():
    # a nested dissection's point: far less fill than the input's order or a random one
    V, F = gallery.bumpy_sphere(4)
    A = cotangent_laplacian(V, F) + sp.eye(len(V))
    nd = _fill(A, _order(V, F))
    random = _fill(A, np.random.default_rng(0).permutation(len(V)))
    given = _fill(A, np.arange(len(V)))
    assert nd < 0.5 * min(random, given), (nd, random, given)


def test_a_map_factorised_in_the_order_is_the_same_map(monkeypatch):
    # large meshes are factorised in this order; below the threshold too when it is lowered
    import conformap.maps.sphere as sphere

    V, F = gallery.bumpy_sphere(4)
    plain = sphere_map(V, F, quality="fast")
    monkeypatch.setattr(sphere, "ORDER_MIN_VERTICES", 0)
    ordered = sphere_map(V, F, quality="fast")
    assert degree(ordered.S, F) == pytest.approx(1.0, abs=1e-9) and flipped_faces(ordered.S, F).size == 0
    a, b = angle_distortion(V, plain.S, F).mean(), angle_distortion(V, ordered.S, F).mean()
    assert abs(a - b) < 0.01 * a


def test_the_compiled_order_is_numpys(monkeypatch):
    import conformap._compiled.kernels as kernels

    if kernels.load() is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    V, F = gallery.bumpy_sphere(6)
    assert len(V) >= kernels.MIN_POINTS
    compiled = [_order(V, F, leaf=leaf) for leaf in (1, 64)]
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    for got, leaf in zip(compiled, (1, 64), strict=True):
        np.testing.assert_array_equal(got, _order(V, F, leaf=leaf))


def _forced_layout(monkeypatch):
    """Every mesh mapped in the spatial face order (the layout large, badly numbered meshes get)."""
    import conformap.mesh.ordering as ordering

    monkeypatch.setattr(ordering, "LAYOUT_MIN_FACES", 0)
    monkeypatch.setattr(ordering, "LAYOUT_SHARE", 1.01)


def test_the_spatial_face_order_puts_neighbours_together():
    from conformap.mesh.ordering import _neighbour_share, spatial_face_order

    V, F = gallery.bumpy_sphere(7)  # (numbered by subdivision: consecutive faces far apart)
    order = spatial_face_order(V, F)
    assert order is not None and np.array_equal(np.sort(order), np.arange(len(F)))
    assert _neighbour_share(F) < 0.05 < 0.7 < _neighbour_share(F[order])
    assert spatial_face_order(V, F[order]) is None  # (a local order is kept)
    assert spatial_face_order(*gallery.bumpy_sphere(4)) is None  # (too small to pay)


def test_morton_codes_interleave_the_coordinates():
    from conformap.mesh.ordering import morton_codes

    X = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    c = morton_codes(X)
    assert c[0] == 0 and c[4] == c[1] | c[2] | c[3] and c[2] == c[1] << np.uint64(1) and c[3] == c[1] << np.uint64(2)
    assert morton_codes(np.zeros((3, 3))).tolist() == [0, 0, 0]  # (all points at one place)


@pytest.mark.parametrize(
    "options",
    [{}, {"puncture": 17}, {"north": 5}, {"north": 5, "south": 40, "meridian": 99}, {"north_point": (0.3, 0.5, 0.8)}],
)
def test_a_map_in_the_spatial_layout_is_the_same_map_in_the_input_numbers(monkeypatch, options):
    # the icosphere ties many faces for the default puncture and many vertices for the default
    # poles: they must go by the input's numbers, as must every face the result and report name
    import conformap.maps.sphere as sphere

    V, F = gallery.icosphere(3)
    V = V * [1.0, 0.9, 0.8]
    plain = {method: sphere.SphereMapper(V, F).map(method=method, **options) for method in ("paper", "conformal")}
    _forced_layout(monkeypatch)
    mapper = sphere.SphereMapper(V, F)
    assert mapper.context.face_order is not None and mapper.context.vertex_order is not None
    for method, ref in plain.items():
        laid = mapper.map(method=method, **options)
        assert laid.puncture_face == ref.puncture_face == laid.steps[0].detail["face"]
        assert laid.poles == ref.poles and np.array_equal(laid.F, F)
        if "north_point" in options:
            assert laid.north_point[0] == ref.north_point[0]
            np.testing.assert_allclose(laid.north_point[1], ref.north_point[1], atol=1e-12)
        assert [s.kind for s in laid.steps] == [s.kind for s in ref.steps]
        assert degree(laid.S, F) == pytest.approx(1.0, abs=1e-9)
        if method == "paper":  # (two solves and a Moebius map: the same map but for rounding)
            np.testing.assert_allclose(laid.S, ref.S, atol=1e-9)
        else:  # (a refinement's stopping rule may fall a step apart on rounding: the quality is held)
            assert flipped_faces(laid.S, F).size == 0
            a, b = angle_distortion(V, ref.S, F).mean(), angle_distortion(V, laid.S, F).mean()
            assert abs(a - b) < 0.02 * a


def test_the_samples_are_of_the_input_faces_and_vertices_whatever_their_numbers(monkeypatch):
    from conformap._numeric import fixed_sample
    from conformap.maps.sphere import SphereMapper

    V, F = gallery.bumpy_sphere(3)
    _forced_layout(monkeypatch)
    ctx = SphereMapper(V, F).context
    assert ctx.vertex_order is not None and not np.array_equal(ctx.vertex_order, np.arange(len(V)))
    np.testing.assert_array_equal(ctx.vertex_order[ctx.F], F[ctx.face_order])  # (the same faces, renumbered)
    rows = ctx.face_sample(100)
    assert np.all(np.diff(rows) > 0)  # (sorted rows of ctx.F)
    assert sorted(map(tuple, ctx.vertex_order[ctx.F[rows]])) == sorted(map(tuple, F[fixed_sample(len(F), 100)]))
    assert [ctx.context_face(ctx.input_face(f)) for f in (0, 7, len(F) - 1)] == [0, 7, len(F) - 1]
    verts = ctx.vertex_sample(50)
    assert np.all(np.diff(verts) > 0) and sorted(ctx.vertex_order[verts]) == fixed_sample(len(V), 50).tolist()
    assert [ctx.context_vertex(ctx.input_vertex(v)) for v in (0, 7, len(V) - 1)] == [0, 7, len(V) - 1]
    X = np.arange(len(V))[:, None] * [1.0, 2.0]
    np.testing.assert_array_equal(ctx.to_input(X[ctx.vertex_order]), X)  # (rows back in the input's order)


def test_the_first_use_order_is_the_same_compiled_or_not(monkeypatch):
    from conformap.mesh.ordering import first_use_order

    V, F = gallery.bumpy_sphere(6)  # (81,920 faces: the compiled pass where numba is installed)
    F = np.vstack([F[np.argsort(F[:, 1], kind="stable")], [[0, 1, 2]]])
    n = len(V) + 1  # (a vertex, the last, that no face uses: kept, last)
    order = first_use_order(F, n)
    assert order[-1] == n - 1 and np.array_equal(np.sort(order), np.arange(n))
    first = {}
    for k, v in enumerate(F.ravel()):
        first.setdefault(int(v), k)
    assert order[:-1].tolist() == sorted(first, key=first.get)
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    np.testing.assert_array_equal(first_use_order(F, n), order)


def test_the_compiled_face_layout_is_numpys(monkeypatch):
    import conformap._compiled.kernels as kernels
    from conformap.mesh.ordering import spatial_face_order

    if kernels.load() is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    V, F = gallery.bumpy_sphere(7)
    V = V * [1.0, 0.6, 0.3] - [0.2, 5.0, 0.1]  # (a cube whose corner is not the origin, coordinates of both signs)
    compiled = spatial_face_order(V, F)
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    np.testing.assert_array_equal(compiled, spatial_face_order(V, F))
