"""The nested-dissection elimination order (conformap.ordering) and its use by the map."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from conformap import gallery, sphere_map
from conformap.distortion import angle_distortion, degree, flipped_faces
from conformap.laplacian import LowerPattern, cotangent_laplacian
from conformap.ordering import geometric_nested_dissection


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
    import conformap.sphere as sphere

    V, F = gallery.bumpy_sphere(4)
    plain = sphere_map(V, F, quality="fast")
    monkeypatch.setattr(sphere, "ORDER_MIN_VERTICES", 0)
    ordered = sphere_map(V, F, quality="fast")
    assert degree(ordered.S, F) == pytest.approx(1.0, abs=1e-9) and flipped_faces(ordered.S, F).size == 0
    a, b = angle_distortion(V, plain.S, F).mean(), angle_distortion(V, ordered.S, F).mean()
    assert abs(a - b) < 0.01 * a


def test_the_compiled_order_is_numpys(monkeypatch):
    import conformap._kernels as kernels

    if kernels.load() is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    V, F = gallery.bumpy_sphere(6)
    assert len(V) >= kernels.MIN_POINTS
    compiled = [_order(V, F, leaf=leaf) for leaf in (1, 64)]
    monkeypatch.setattr(kernels, "load", lambda: None)
    for got, leaf in zip(compiled, (1, 64), strict=True):
        np.testing.assert_array_equal(got, _order(V, F, leaf=leaf))
