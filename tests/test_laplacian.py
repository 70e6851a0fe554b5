import numpy as np
import pytest
import scipy.sparse as sp

from conformap import cotangent_laplacian, gallery
from conformap.linalg.laplacian import cotangents


def test_cotangents_of_a_right_triangle():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0]])
    C = cotangents(V, np.array([[0, 1, 2]]))
    # right angle at 0; angle at 1 has tan = 1/2, angle at 2 has tan = 2
    np.testing.assert_allclose(C, [[0.0, 2.0, 0.5]], atol=1e-15)


@pytest.mark.parametrize(
    "make, degree",
    [(gallery.tetrahedron, 3), (gallery.octahedron, 4)],
)
def test_regular_solids_by_hand(make, degree):
    # Every face is equilateral: each edge is opposite two 60-degree angles,
    # so D_PQ = -(2 cot 60)/2 = -1/sqrt(3) and D_PP = degree/sqrt(3).
    V, F = make()
    D = cotangent_laplacian(V, F).toarray()
    n = len(V)
    adj = np.zeros((n, n), bool)
    for f in F:
        for k in range(3):
            adj[f[k], f[(k + 1) % 3]] = adj[f[(k + 1) % 3], f[k]] = True
    expected = np.where(adj, -1 / np.sqrt(3), 0.0)
    np.fill_diagonal(expected, degree / np.sqrt(3))
    np.testing.assert_allclose(D, expected, atol=1e-14)


def test_properties_on_a_bumpy_surface():
    V, F = gallery.bumpy_sphere(3)
    D = cotangent_laplacian(V, F)
    assert abs(D - D.T).max() == 0.0
    np.testing.assert_allclose(D @ np.ones(len(V)), 0.0, atol=1e-12)
    w = np.linalg.eigvalsh(D.toarray())
    assert w[0] > -1e-10 and w[1] > 1e-6  # PSD, kernel = constants only


def test_dirichlet_energy_of_a_linear_function_is_its_area_times_gradient():
    # x^T D x = integral of |grad u|^2: for u = x on a flat square of area 4, that is 4.
    V = np.array([[-1.0, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0.2, 0.1, 0]])
    F = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    D = cotangent_laplacian(V, F)
    u = V[:, 0]
    assert u @ (D @ u) == pytest.approx(4.0, rel=1e-13)
    # and a linear function is discrete-harmonic at the interior vertex
    assert (D @ u)[4] == pytest.approx(0.0, abs=1e-13)


def test_the_lower_pattern_is_the_same_compiled_and_in_numpy(monkeypatch):
    # LowerPattern by counting sorts (numba) against scipy's assembly: the same pattern and slots
    import conformap._compiled.kernels as kernels
    from conformap.linalg.laplacian import LowerPattern, edge_weight_laplacian

    if kernels.load() is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    V, F = gallery.bumpy_sphere(6)
    assert len(F) >= kernels.MIN_FACES
    compiled = LowerPattern(F, len(V))
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    plain = LowerPattern(F, len(V))
    for name in ("indices", "indptr", "_edge", "_diag"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name))
    w = np.random.default_rng(0).random(F.shape)
    K = edge_weight_laplacian(F, w, len(V))
    L = compiled.lower(w)
    assert abs(L + L.T - sp.diags(L.diagonal()) - K).max() < 1e-12
