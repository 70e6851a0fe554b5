import numpy as np
import pytest

from _common import DATA
from conformap import LaplacianSolver, SolverError, cotangent_laplacian, gallery, read_mesh, sphere_map
from conformap._optional import installed
from conformap.backend import CHOLESKY_BACKENDS
from conformap.linalg.solve import solve_laplacian


def _skip_unless_installed(backend: str) -> None:
    """Skip a test of the CHOLMOD backend where cvxopt is missing or switched off."""
    from conformap.backend import cholesky_backend

    if backend == "cholmod" and cholesky_backend("auto") != "cholmod":
        pytest.skip("cvxopt (the fast extra) is not installed, or CONFORMAP_CHOLMOD=0: SuperLU is the backend")


def _rhs(n, seed=0):
    f = np.random.default_rng(seed).normal(size=n)
    return f - f.mean()


@pytest.mark.parametrize("method", ["direct", "cg"])
def test_relative_residual_and_zero_mean(method):
    V, F = gallery.bumpy_sphere(3)
    D = cotangent_laplacian(V, F)
    f = _rhs(len(V))
    x, info = solve_laplacian(D, f, method)
    assert np.linalg.norm(D @ x - f) / np.linalg.norm(f) < 1e-10
    assert info.residuals[0] < 1e-10
    assert abs(x.mean()) < 1e-12
    if method == "cg":
        assert info.iterations[0] > 0


def test_factorisation_is_reused_for_several_right_hand_sides():
    V, F = gallery.icosphere(3)
    D = cotangent_laplacian(V, F)
    s = LaplacianSolver(D)
    lu = s.factor
    X, info = s.solve_many([_rhs(len(V), k) for k in range(3)])
    assert s.factor is lu and len(info.residuals) == 3 and max(info.residuals) < 1e-10
    assert not np.allclose(X[0], X[1])


@pytest.mark.parametrize("backend", CHOLESKY_BACKENDS)
def test_several_right_hand_sides_in_one_block_match_one_by_one(backend):
    # the direct method solves the columns as one block: the same solutions and records as alone,
    # a column not summing to zero projected first and a zero column solved as zero
    from conformap.backend import resolve_backend

    _skip_unless_installed(backend)
    V, F = gallery.icosphere(3)
    s = LaplacianSolver(cotangent_laplacian(V, F), backend=resolve_backend(backend))
    cols = [_rhs(len(V), 0), _rhs(len(V), 1) + 0.25, np.zeros(len(V))]
    X, info = s.solve_many(cols)
    assert s.factor.backend == backend
    for x, f, res in zip(X, cols, info.residuals, strict=True):
        alone, one = s.solve(f)
        assert np.abs(x - alone).max() <= 1e-10 * np.abs(alone).max(initial=1.0)
        assert abs(res - one.residuals[0]) <= 1e-10 and x.flags.c_contiguous
    assert not np.any(X[2]) and info.residuals[2] == 0.0 and info.iterations == [0, 0, 0]


def test_solves_keep_no_shared_state():
    # each solve returns its own record; the solver's state does not change with use
    V, F = gallery.icosphere(2)
    s = LaplacianSolver(cotangent_laplacian(V, F), "cg")
    _, a = s.solve(_rhs(len(V), 0))
    _, b = s.solve(_rhs(len(V), 1))
    assert len(a.iterations) == len(b.iterations) == 1 and a.iterations[0] > 0
    assert not hasattr(s, "info")
    both = a + b
    assert both.iterations == a.iterations + b.iterations and both.residuals == a.residuals + b.residuals


def test_right_hand_side_is_projected_onto_the_complement_of_constants():
    V, F = gallery.icosphere(2)
    D = cotangent_laplacian(V, F)
    f = _rhs(len(V))
    x1, _ = LaplacianSolver(D).solve(f)
    x2, _ = LaplacianSolver(D).solve(f + 3.0)  # constant part is not in the range of D
    np.testing.assert_allclose(x1, x2, atol=1e-12)


@pytest.mark.parametrize(
    "mesh",
    ["octahedron", "icosphere", "bumpy_sphere", "ellipsoid", "spot"],
)
def test_cg_and_direct_agree(mesh):
    if mesh == "spot":
        mf = read_mesh(DATA / "spot.obj")
        V, F = mf.V, mf.F
    else:
        V, F = getattr(gallery, mesh)()
    a = sphere_map(V, F, solver="direct", method="paper")
    b = sphere_map(V, F, solver="cg", method="paper")
    assert np.abs(a.S - b.S).max() < 1e-8
    assert np.abs(a.z - b.z).max() / np.abs(a.z).max() < 1e-8
    assert max(b.solve.residuals) < 1e-11 and max(a.solve.residuals) < 1e-11


def test_cg_that_cannot_converge_raises():
    V, F = gallery.bumpy_sphere(3)
    D = cotangent_laplacian(V, F)
    with pytest.raises(SolverError, match="did not converge in"):
        LaplacianSolver(D, "cg", maxiter=3).solve(_rhs(len(V)))


def test_unknown_solver_is_a_value_error():
    V, F = gallery.octahedron()
    with pytest.raises(ValueError, match="unknown solver 'lu'"):
        LaplacianSolver(cotangent_laplacian(V, F), "lu")


def test_spd_factor_solves_and_names_a_singular_matrix():
    import scipy.sparse as sp

    from conformap import SolverError
    from conformap.linalg.factor import SPDFactor
    from conformap.mesh.geometry import vertex_areas

    V, F = gallery.icosphere(3)
    D = cotangent_laplacian(V, F)
    A = sp.diags(vertex_areas(V, F)) + 0.01 * D  # the heat method's matrix
    b = np.random.default_rng(0).normal(size=len(V))
    x = SPDFactor(A).solve(b)
    assert np.linalg.norm(A @ x - b) / np.linalg.norm(b) < 1e-12
    with pytest.raises(SolverError, match="factorising the test matrix failed"):
        SPDFactor(sp.csr_matrix((3, 3)), "the test matrix")


def _skip_without_pyamg() -> None:
    pytest.importorskip("pyamg", reason="pyamg (the amg extra) is not installed")


def _dirichlet_problem(method: str, level: int, count: int, seed: int):
    """A bumpy sphere's cotangent matrix, ``count`` random held vertices and complex values on them."""
    if method == "amg":
        _skip_without_pyamg()
    V, F = gallery.bumpy_sphere(level)
    rng = np.random.default_rng(seed)
    held = rng.choice(len(V), count, replace=False)
    return cotangent_laplacian(V, F).tocsr(), held, rng.normal(size=count) + 1j * rng.normal(size=count), rng


@pytest.mark.parametrize("method", ["direct", "cg", "amg"])
def test_dirichlet_solve_is_harmonic_off_the_held_vertices(method):
    from conformap.linalg.solve import solve_dirichlet

    D, held, values, _ = _dirichlet_problem(method, 3, 40, 2)
    u, info = solve_dirichlet(D, held, values, method)
    assert u.dtype == complex and np.array_equal(u[held], values)
    free = np.setdiff1d(np.arange(D.shape[0]), held)
    r = D @ u
    # D u vanishes on the free vertices, relative to the size of its terms
    assert np.abs(r[free]).max() < 1e-9 * np.abs(D).max() * np.abs(values).max()
    assert len(info.residuals) == 2 and max(info.residuals) < 1e-9
    # a constant on the held vertices extends to the constant
    c, _ = solve_dirichlet(D, held, np.full(40, 2.5), method)
    assert np.abs(c - 2.5).max() < 1e-8


@pytest.mark.parametrize("method", ["cg", "amg"])
def test_dirichlet_cg_started_near_the_answer_takes_fewer_iterations_to_the_same_solution(method):
    from conformap.linalg.solve import solve_dirichlet

    D, held, values, rng = _dirichlet_problem(method, 4, 60, 4)
    u, info = solve_dirichlet(D, held, values, method, rtol=1e-10)
    near = u + 1e-4 * np.abs(u).max() * rng.normal(size=len(u))
    near[0] = np.inf  # (a vertex at the chart's infinity starts at 0)
    v, started = solve_dirichlet(D, held, values, method, rtol=1e-10, guess=near)
    assert np.array_equal(v[held], values) and max(started.residuals) < 1e-9
    assert np.abs(v - u).max() < 1e-7 * np.abs(u).max()
    assert max(started.iterations) < min(info.iterations)


def test_dirichlet_solve_rejects_an_unknown_solver():
    from conformap import OptionError
    from conformap.linalg.solve import solve_dirichlet

    V, F = gallery.octahedron()
    with pytest.raises(OptionError, match="unknown solver 'lu'"):
        solve_dirichlet(cotangent_laplacian(V, F), np.array([0]), np.array([1.0]), "lu")


@pytest.mark.parametrize("backend", CHOLESKY_BACKENDS)
def test_each_cholesky_backend_solves_and_refactors(backend):
    import scipy.sparse as sp

    from conformap.linalg.factor import SPDFactor

    _skip_unless_installed(backend)
    V, F = gallery.bumpy_sphere(2)
    D = cotangent_laplacian(V, F)
    A = (D + sp.diags(0.01 * D.diagonal())).tocsr()
    b = np.random.default_rng(1).normal(size=(len(V), 3))
    f = SPDFactor(A, backend=backend)
    assert f.backend == backend
    for M in (A, A + sp.diags(np.linspace(0.1, 1.0, len(V)))):  # same pattern, new values
        x = f.refactor(M).solve(b)
        assert np.linalg.norm(M @ x - b) / np.linalg.norm(b) < 1e-12
        assert np.linalg.norm(M @ f.solve(b[:, 0]) - b[:, 0]) / np.linalg.norm(b[:, 0]) < 1e-12
    other = SPDFactor(A, backend="superlu")
    x = f.refactor(A).solve(b)
    np.testing.assert_allclose(x, other.solve(b), rtol=1e-9, atol=1e-12)
    # Block solves in a row (CHOLMOD's reuses its right-hand side's buffers) give arrays of their own.
    kept = x.copy()
    x2, x3 = f.solve(2.0 * b), f.solve(b[:, :2])
    np.testing.assert_array_equal(x, kept)
    np.testing.assert_allclose(x2, 2.0 * kept, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(x3, kept[:, :2], rtol=1e-12, atol=1e-14)
    assert x2.flags.c_contiguous and x2.flags.owndata and x2.flags.writeable
    z = b.copy()  # (zeros: CHOLMOD's block solve takes the columns as a sparse matrix, which drops them)
    z[:, 1], z[::3] = 0.0, 0.0
    x = f.solve(z)
    assert x.shape == z.shape and not x[:, 1].any()
    assert np.linalg.norm(A @ x - z) / np.linalg.norm(z) < 1e-12
    with pytest.raises(SolverError, match="the test matrix"):
        SPDFactor(sp.csr_matrix(A.shape), "the test matrix", backend=backend)


@pytest.mark.parametrize("backend", CHOLESKY_BACKENDS)
def test_a_factor_from_the_lower_triangle_of_a_fixed_pattern(backend):
    # the refinement's preconditioner: new weights on the mesh's edges each pass, given as the
    # lower triangle only (LowerPattern), factorised and refactorised with the same answers as the
    # assembled matrix
    import scipy.sparse as sp

    from conformap.linalg.factor import SPDFactor
    from conformap.linalg.laplacian import LowerPattern, edge_weight_laplacian

    _skip_unless_installed(backend)
    V, F = gallery.bumpy_sphere(2)
    rng = np.random.default_rng(2)
    pattern = LowerPattern(F, len(V))
    b = rng.normal(size=(len(V), 3))
    f = None
    for _ in range(2):
        w = rng.random(F.shape) + 0.1
        K = edge_weight_laplacian(F, w, len(V))
        K = K + sp.diags(0.01 * K.diagonal())
        L = pattern.lower(w, 0.01)
        assert abs(L - sp.tril(K)).max() < 1e-12 * abs(K).max()
        f = SPDFactor.from_lower(L, backend=backend) if f is None else f.refactor_lower(L)
        assert f.backend == backend
        x = f.solve(b)
        assert np.linalg.norm(K @ x - b) / np.linalg.norm(b) < 1e-12
        assert abs(f.matrix - K).max() < 1e-12 * abs(K).max()


@pytest.mark.parametrize("backend", CHOLESKY_BACKENDS)
def test_factors_sharing_an_analysis_take_turns(backend):
    # the map's cotangent factor, the correction's Dirichlet factor and the refinement's
    # preconditioner share one CHOLMOD analysis; each must still solve with its own matrix,
    # in any order of solves, and a failed factorisation must not spoil the others
    import scipy.sparse as sp

    from conformap.linalg.factor import SPDFactor
    from conformap.linalg.laplacian import LowerPattern

    _skip_unless_installed(backend)
    V, F = gallery.bumpy_sphere(2)
    rng = np.random.default_rng(3)
    pattern = LowerPattern(F, len(V))
    Ls = [pattern.lower(rng.random(F.shape) + 0.1, 0.01) for _ in range(3)]
    first = SPDFactor.from_lower(Ls[0], backend=backend)
    factors = [first] + [SPDFactor.from_lower(L, backend=backend, share=first) for L in Ls[1:]]
    assert [f.shares_analysis for f in factors] == [False] + [backend == "cholmod"] * 2
    b = rng.normal(size=(len(V), 2))
    for k in (2, 0, 1, 1, 0, 2):
        K = factors[k].matrix
        x = factors[k].solve(b)
        assert np.linalg.norm(K @ x - b) / np.linalg.norm(b) < 1e-12
        x = factors[k].solve(b[:, 0])
        assert np.linalg.norm(K @ x - b[:, 0]) / np.linalg.norm(b[:, 0]) < 1e-12
    bad = Ls[0].copy()
    bad.data[:] = 0.0  # singular, same pattern
    with pytest.raises(SolverError, match="the bad matrix"):
        SPDFactor.from_lower(bad, "the bad matrix", backend=backend, share=first)
    x = factors[1].solve(b)
    assert np.linalg.norm(factors[1].matrix @ x - b) / np.linalg.norm(b) < 1e-12
    # refactorised in place with new values, the first (whose matrix the others copy) too
    for k, L in ((0, Ls[2]), (1, Ls[0]), (2, pattern.lower(rng.random(F.shape) + 0.1, 0.01))):
        factors[k].refactor_lower(L)
    for k in (1, 0, 2):
        x = factors[k].solve(b)
        assert np.linalg.norm(factors[k].matrix @ x - b) / np.linalg.norm(b) < 1e-12
    other = SPDFactor.from_lower(sp.tril(sp.eye(5), format="csc"), backend=backend, share=first)
    assert not other.shares_analysis  # (another pattern: its own analysis)


def test_unknown_cholesky_backend_is_an_option_error():
    from conformap import OptionError
    from conformap.backend import cholesky_backend

    with pytest.raises(OptionError, match="superlu"):
        cholesky_backend("mumps")


def test_a_zero_diagonal_entry_keeps_its_place_in_the_pattern():
    # scipy drops exact zeros in arithmetic; the direct solver's pattern (shared by the map's
    # factorisations) and the Dirichlet solve need every diagonal entry stored
    import scipy.sparse as sp

    from conformap.linalg.factor import _with_diagonal, lower_triangle
    from conformap.linalg.solve import solve_dirichlet

    V, F = gallery.icosphere(2)
    D = cotangent_laplacian(V, F).tolil()
    D[5, 5] = 0.0  # (not a Laplacian any more at vertex 5, which is held below)
    D = sp.csr_matrix(D)
    D.eliminate_zeros()
    L = lower_triangle(D)
    assert _with_diagonal(L)[0] is L and L[5, 5] == 0 and (abs(L - sp.tril(D)).max() == 0)
    held = np.array([5, 7, 9])
    u, info = solve_dirichlet(D, held, np.array([1.0, 2.0, 3.0]))
    assert np.array_equal(u[held], [1.0, 2.0, 3.0]) and max(info.residuals) < 1e-10


def test_multigrid_solver_solves_to_its_tolerance():
    _skip_without_pyamg()
    V, F = gallery.bumpy_sphere(4)
    D = cotangent_laplacian(V, F)
    s = LaplacianSolver(D, "amg", rtol=1e-11)
    assert s.method == "amg" and s.factor is None
    f = _rhs(len(V), 4)
    x, info = s.solve(f)
    assert info.method == "amg" and info.backend == "pyamg" and 0 < info.iterations[0] < 100
    assert np.linalg.norm(D @ x - f) / np.linalg.norm(f) < 1e-10 and abs(x.mean()) < 1e-12
    np.testing.assert_allclose(x, LaplacianSolver(D, "direct").solve(f)[0], atol=1e-8 * np.abs(x).max())


def test_a_multigrid_v_cycle_is_a_symmetric_positive_definite_approximate_inverse():
    import scipy.sparse as sp

    from conformap.linalg.iterative import MultigridPreconditioner

    _skip_without_pyamg()
    V, F = gallery.bumpy_sphere(4)
    D = cotangent_laplacian(V, F)
    A = (D + sp.diags(1e-3 * D.diagonal())).tocsr()
    M = MultigridPreconditioner(A)
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=(2, len(V)))
    Mx, My = M.solve(x), M.solve(y)
    assert abs(y @ Mx - x @ My) < 1e-10 * np.linalg.norm(Mx) * np.linalg.norm(y)  # symmetric
    assert x @ Mx > 0 and y @ My > 0
    assert np.linalg.norm(A @ Mx - x) < 0.5 * np.linalg.norm(x)  # a good deal of A^-1
    B = np.stack([x, y], axis=1)
    np.testing.assert_allclose(M.solve(B), np.stack([Mx, My], axis=1))  # columns one by one
    L = sp.tril(2.0 * A).tocsc()
    M.refactor_lower(L)  # (a hierarchy for 2 A: its V-cycle about half the one before)
    assert np.linalg.norm(2.0 * (A @ M.solve(x)) - x) < 0.5 * np.linalg.norm(x)
    assert abs(M.matrix - 2.0 * A).max() < 1e-12 * abs(A).max()


def test_auto_takes_multigrid_only_where_cholmod_is_missing_and_the_mesh_is_large(monkeypatch):
    import conformap.linalg.solve as cs
    from conformap import MissingDependencyError, OptionError
    from conformap.backend import Backend

    big = cs.AMG_MIN_VERTICES
    assert cs.resolve_solver("auto", 10 * big, Backend(cholesky="cholmod", multigrid=True)) == "direct"
    amg = Backend(cholesky="superlu", multigrid=True)
    assert [cs.resolve_solver("auto", n, amg) for n in (big - 1, big)] == ["direct", "amg"]
    assert [cs.resolve_solver(m, big, amg) for m in ("direct", "cg", "amg")] == ["direct", "cg", "amg"]
    assert cs.resolve_solver("auto", 10 * big, Backend(cholesky="superlu")) == "direct"
    with pytest.raises(MissingDependencyError, match=r"pip install 'conformap\[amg\]'"):
        cs.resolve_solver("amg", 10, Backend())
    with pytest.raises(OptionError, match="unknown solver 'lu'"):
        cs.resolve_solver("lu", 10)


def test_a_sphere_map_with_the_multigrid_solver():
    from conformap import SphereMapper

    _skip_without_pyamg()
    V, F = gallery.bumpy_sphere(4)
    mapper = SphereMapper(V, F, solver="amg")
    assert mapper.solver.method == "amg" and mapper.context.one_map().preconditioner.multigrid
    m = mapper.map()
    d, ref = m.distortion(), sphere_map(V, F, solver="direct").distortion()
    assert m.solve.method == "amg" and m.solve.backend == "pyamg" and max(m.solve.residuals) < 1e-9
    assert d["flipped"] == 0 and abs(d["degree"] - 1) < 1e-9
    assert d["angle_mean"] < 1.05 * ref["angle_mean"]  # (a V-cycle in place of the exact preconditioner)
    assert SphereMapper(V, F).solver.method == "direct"  # (auto, on a small mesh)


def test_a_multigrid_map_is_reproducible_and_leaves_numpys_random_numbers_alone():
    # (pyamg's default prolongation smoother estimates a spectral radius from np.random.rand: two
    # maps of one mesh differed by about 1e-8, and each advanced the caller's random generator)
    _skip_without_pyamg()
    V, F = gallery.bumpy_sphere(3)
    legacy = np.random  # (numpy's global generator, the one pyamg draws from)
    state = legacy.get_state()
    first = sphere_map(V, F, solver="amg", quality="fast").S
    assert all(np.array_equal(a, b) for a, b in zip(legacy.get_state(), state, strict=True))  # (drew nothing)
    legacy.set_state(("MT19937", np.arange(624, dtype=np.uint32), 0, 0, 0.0))  # (another state)
    assert np.array_equal(sphere_map(V, F, solver="amg", quality="fast").S, first)  # (nor depends on it)
    legacy.set_state(state)


@pytest.mark.parametrize("columns", [1, 2, 3, 5])
def test_quadratic_form_of_a_factored_matrix(columns):
    # sum_j x_j . A x_j from the lower triangle (the kernels' pass for three columns) or A's product
    from conformap.linalg.factor import SPDFactor, from_lower_triangle
    from conformap.linalg.laplacian import LowerPattern, cotangents

    V, F = gallery.icosphere(2)
    L = LowerPattern(F, len(V)).lower(cotangents(V, F) + 0.2, 1e-3)
    X = np.random.default_rng(columns).normal(size=(len(V), columns))
    for factor in (SPDFactor.from_lower(L), SPDFactor(from_lower_triangle(L))):
        assert factor.quadratic(X) == pytest.approx(float(np.sum(X * (factor.matrix @ X))), rel=1e-12)
    assert SPDFactor(from_lower_triangle(L)).lower is None


def test_the_three_methods_solve_one_dirichlet_problem_alike():
    # one formulation (D with the held rows the identity's) whatever solves it
    from conformap.linalg.solve import solve_dirichlet

    methods = ["direct", "cg", "amg"] if installed("pyamg") else ["direct", "cg"]
    D, held, values, _ = _dirichlet_problem("direct", 3, 40, 5)
    u = {m: solve_dirichlet(D, held, values, m, rtol=1e-12)[0] for m in methods}
    for m in methods[1:]:
        assert np.abs(u[m] - u["direct"]).max() < 1e-8 * np.abs(values).max()
