"""Trading angle for area (the paper's 5.3): every balance keeps the map bijective, and more
balance gives less area error."""

import numpy as np
import pytest

from _common import DATA, SHARED
from conformap import read_mesh, sphere_map
from conformap.mesh.distortion import degree, distortion_summary
from conformap.mesh.geometry import orientation
from conformap.refine.tradeoff import trade_angle_for_area


def _figures(V, S, F):
    d = distortion_summary(V, S, F)
    return d["log_area_mean_abs"], d["angle_mean"]


def test_balance_0_is_the_map_itself_and_the_range_is_checked():
    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, quality="fast")
    S2, info = trade_angle_for_area(mf.V, m.F, m.S, 0.0)
    assert np.array_equal(S2, m.S) and info.iterations == 0
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="balance"):
            trade_angle_for_area(mf.V, m.F, m.S, bad)


@pytest.mark.parametrize(
    "path",
    [DATA / "spot.obj", pytest.param(SHARED / "screwdriver.obj", marks=pytest.mark.slow)],
    ids=["spot", "screwdriver"],
)
def test_more_balance_is_less_area_error_and_every_map_stays_bijective(path):
    if not path.exists():
        pytest.skip(f"{path} is not here (../shared/meshes)")
    mf = read_mesh(path)
    m = sphere_map(mf.V, mf.F)
    area0, angle0 = _figures(mf.V, m.S, m.F)
    areas = []
    for balance in (0.5, 1.0):
        S2, info = trade_angle_for_area(mf.V, m.F, m.S, balance)
        assert np.count_nonzero(orientation(S2, m.F) <= 0) == 0 and info.stopped != "blocked"
        assert degree(S2, m.F) == pytest.approx(1.0, abs=1e-9)
        assert np.abs(np.linalg.norm(S2, axis=1) - 1).max() < 1e-12
        areas.append(_figures(mf.V, S2, m.F)[0])
    assert max(areas) < area0 and areas[-1] == min(areas) and areas[-1] < 0.1 * area0


def test_a_balance_starts_from_stretch_steps_towards_its_own_areas():
    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, quality="fast")
    _, info = trade_angle_for_area(mf.V, m.F, m.S, 0.5, iterations=2)
    assert info.stretch is not None and info.stretch.iterations > 0
    _, fixed = trade_angle_for_area(mf.V, m.F, m.S, weights=(1.0, 1.0, 0.0), iterations=2)
    assert fixed.stretch is None  # (explicit weights descend from the map as it is)


@pytest.mark.slow
def test_half_the_area_error_at_most_twice_the_angle_error_where_the_map_crowds():
    # (cheburashka's ears: from the conformal map alone the trade's steps were cut by folds, 4.7x)
    path = SHARED / "cheburashka.obj"
    if not path.exists():
        pytest.skip(f"{path} is not here (../shared/meshes)")
    mf = read_mesh(path)
    m0, m = sphere_map(mf.V, mf.F), sphere_map(mf.V, mf.F, balance=0.5)
    area0, angle0 = _figures(mf.V, m0.S, m0.F)
    assert np.count_nonzero(orientation(m.S, m.F) <= 0) == 0
    area, angle = _figures(mf.V, m.S, m.F)
    assert area <= 0.5 * area0 and angle <= 2.0 * angle0


def test_a_proximal_step_is_the_least_of_its_model_and_damps_the_log_areas():
    from conformap.backend import resolve_backend
    from conformap.linalg.laplacian import LowerPattern
    from conformap.mesh.geometry import face_areas
    from conformap.refine import tradeoff as t

    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, quality="fast")
    F, n = m.F, len(mf.V)
    s = t._state(m.S, F, t._targets(mf.V, F, face_areas(mf.V, F), False))
    w = (1.0 / (3 * len(F)), 0.01 / len(F), 0.0)
    r, G = t._residuals(s, w), t._gradients(s, w)

    def rows(u):  # (each residual row's first-order change along u, the area row centred)
        d = np.einsum("mrkx,mkx->mr", G, u[F])
        d[:, 3] -= d[:, 3].mean()
        return d

    def model(u, proximal):  # (Gauss-Newton's model of the objective, and the proximal term)
        d = rows(u)
        return np.sum((d + r) ** 2) + proximal / w[1] * np.sum(d[:, 3] ** 2)

    steps = {}
    for proximal in (0.0, 1.0 / len(F), 10.0 / len(F)):
        normal = t._NormalEquations(F, n, np.zeros(0, dtype=np.int64), resolve_backend(), LowerPattern(F, n))
        steps[proximal] = normal.step(s, w, proximal)
    for proximal, u in steps.items():
        assert model(u, 0.0) < model(0 * u, 0.0)  # (downhill in the objective's own model)
        if proximal:  # (the least of its model along its ray and a random one, up to the damping, which
            # without the term holds the Moebius motions the angles leave free)
            for v in (u, np.random.default_rng(0).normal(size=u.shape) * np.abs(u).mean()):
                slope = (model(u + 1e-6 * v, proximal) - model(u - 1e-6 * v, proximal)) / 2e-6
                assert abs(slope) < 0.05 * abs(model(1e-6 * v, proximal) - model(-1e-6 * v, proximal)) / 2e-6
    change = [np.linalg.norm(rows(u)[:, 3]) for u in steps.values()]
    assert change[0] > change[1] > change[2]


def _prism():
    """A square prism with its eight corners on one sphere (the shared meshes' ``cube``): the
    radial projection is exact, so balance 1 can even every chord triangle."""
    V = np.array([[1, 0, 1], [0, 1, 1], [-1, 0, 1], [0, -1, 1], [1, 0, -1], [0, 1, -1], [-1, 0, -1], [0, -1, -1]])
    F = [[0, 1, 2], [7, 4, 0], [4, 5, 1], [5, 6, 2], [3, 2, 6], [6, 5, 4]]
    F += [[2, 3, 0], [0, 3, 7], [1, 0, 4], [2, 1, 5], [6, 7, 3], [4, 7, 6]]
    return V.astype(float), np.array(F)


def test_balance_1_evens_the_chord_areas_where_det_parts_from_them():
    # (the prism's large triangles: with det's rows alone balance 1 ended at 13x the conformal map's error)
    V, F = _prism()
    m0, m = sphere_map(V, F), sphere_map(V, F, balance=1.0)
    assert np.count_nonzero(orientation(m.S, m.F) <= 0) == 0
    assert degree(m.S, m.F) == pytest.approx(1.0, abs=1e-9)
    (area0, _), (area, angle) = _figures(V, m0.S, m0.F), _figures(V, m.S, m.F)
    assert area <= 0.1 * area0 and angle < 0.1


def test_balance_1_goes_on_while_its_steps_still_bring_the_error_down():
    # (david_choi's stretch start is nearly authalic: the first steps, at low area weights, raise the
    # error and bring it down again; counted as stalled, balance 1 stopped at the start's 0.032)
    mf = read_mesh(DATA / "david_choi.obj")
    m = sphere_map(mf.V, mf.F, balance=1.0)
    assert np.count_nonzero(orientation(m.S, m.F) <= 0) == 0
    assert degree(m.S, m.F) == pytest.approx(1.0, abs=1e-9)
    assert _figures(mf.V, m.S, m.F)[0] < 0.02


def test_the_chord_area_rows_gradients_are_their_derivatives():
    from conformap import gallery
    from conformap.mesh.geometry import face_areas
    from conformap.refine import tradeoff as t

    V, F = gallery.bumpy_sphere(2)
    m = sphere_map(V, F, quality="fast")
    target = t.replace(t._targets(V, m.F, face_areas(V, m.F), False), chord=True)
    w, s = (1.0, 4.0, 0.0), t._state(m.S, m.F, target)
    G = t._gradients(s, w)[:, 3]  # (m, 3, 3): the area rows', uncentred
    u = np.random.default_rng(1).normal(size=m.S.shape)
    h = 1e-6

    def rows(P):  # (each face's weighted log chord area, before centring)
        c2 = t._state(P, m.F, target).c2
        return np.sqrt(w[1]) * np.log(c2)

    numeric = (rows(m.S + h * u) - rows(m.S - h * u)) / (2 * h)
    analytic = np.einsum("mkx,mkx->m", G, u[m.F])
    assert np.abs(numeric - analytic).max() < 1e-6 * np.abs(analytic).max()


def test_the_normal_equations_pattern_is_the_sorted_pairs_of_every_face():
    from conformap.linalg.laplacian import LowerPattern
    from conformap.refine.tradeoff import _block_pattern

    mf = read_mesh(DATA / "spot.obj")
    F, n = mf.F, len(mf.V)
    pairs = np.triu_indices(6)
    dof = (2 * F[:, :, None] + np.arange(2)).reshape(len(F), 6)
    i, j = dof[:, pairs[0]].ravel(), dof[:, pairs[1]].ravel()
    keys, slot = np.unique(np.minimum(i, j) * 2 * n + np.maximum(i, j), return_inverse=True)
    indptr, indices, slots = _block_pattern(F, n, LowerPattern(F, n), pairs)
    assert np.array_equal(indices, keys % (2 * n))
    assert np.array_equal(indptr, np.searchsorted(keys // (2 * n), np.arange(2 * n + 1)))
    assert np.array_equal(slots.ravel(), slot.ravel())


@pytest.mark.needs("numba")
@pytest.mark.parametrize("threads", [1, 3])
def test_the_compiled_blocks_are_numpys(threads, monkeypatch):
    import dataclasses

    from conformap._compiled import kernels
    from conformap.backend import resolve_backend

    monkeypatch.setattr(kernels, "THREAD_FACES", 0 if threads > 1 else kernels.THREAD_FACES)
    monkeypatch.setattr(kernels, "threads", lambda: threads)  # (3: slices of the faces in threads)

    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, quality="fast")
    if resolve_backend().kernels is None:
        pytest.skip("the compiled kernels are off here (CONFORMAP_NUMBA=0)")
    built = dataclasses.replace(resolve_backend(), every_size=True)
    assert built.faces(len(m.F)) is not None
    plain = dataclasses.replace(built, kernels=None)
    V, F = _prism()  # (whose balance 1 reaches the chord area rows)
    prism = sphere_map(V, F, quality="fast")
    cases = [(mf.V, m, {"balance": 1.0}), (mf.V, m, {"weights": (1.0, 1.0, 2.0)}), (V, prism, {"balance": 1.0})]
    for X, start, kw in cases:
        S1, _ = trade_angle_for_area(X, start.F, start.S, iterations=5, backend=built, **kw)
        S2, _ = trade_angle_for_area(X, start.F, start.S, iterations=5, backend=plain, **kw)
        assert np.abs(S1 - S2).max() < 1e-10
