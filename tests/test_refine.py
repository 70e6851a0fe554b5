"""The default 'conformal' method: flip repair, angle refinement, area normalisation."""

import json

import numpy as np
import pytest

from _common import DATA, REFINED_ATOL, REFINED_RTOL
from conformap import SphereMapper, gallery, read_mesh, refine, sphere_map
from conformap.backend import NUMPY, Backend, resolve_backend
from conformap.cli._steps import step_line, step_lines
from conformap.maps import sphere, stages
from conformap.maps.mobius_search import log_area_objective
from conformap.maps.steps import StepKind
from conformap.mesh.distortion import angle_distortion, corner_angles, degree, flipped_faces
from conformap.mesh.geometry import face_areas
from conformap.refine.descent import refine_angles
from conformap.refine.energies import angle_energy
from conformap.refine.flips import repair_flips
from conformap.refine.polish import POLISH_DEGREES, POLISH_MEAN_SLACK, POLISH_RINGS, polish_worst


@pytest.fixture(scope="module")
def spot():
    mf = read_mesh(DATA / "spot.obj")
    mapper = SphereMapper(mf.V, mf.F)
    return mf, mapper, mapper.map(method="paper"), mapper.map()


def test_default_on_spot_is_bijective_and_beats_the_paper_and_the_peer(spot):
    mf, _, paper, m = spot
    d, p = m.distortion(), paper.distortion()
    assert m.method == "conformal"
    assert d["degree"] == pytest.approx(1.0, abs=1e-9) and d["flipped"] == 0
    assert np.abs(np.linalg.norm(m.S, axis=1) - 1).max() < 1e-12
    # Measured: paper 6.00 / 53.6 deg, LaPy 1.7 (Choi-Lam-Lui) 3.31 / 19.0, conformap 2.72 / 17.0.
    assert d["angle_mean"] < 0.6 * p["angle_mean"] and d["angle_mean"] < 0.92 * 3.31
    assert d["angle_max"] < 19.0 < p["angle_max"]
    assert any(s.kind is StepKind.ANGLE_REFINEMENT and s.iterations > 0 for s in m.steps)
    # the puncture correction removes most of the paper map's error (measured 6.00 -> 3.35 deg),
    # the refinement lowers the energy from there (measured 189 -> 170; 154 with the angle gauge,
    # which spot's gauge towards the centroid directions beats on the mean error, 2.98 -> 2.72)
    (fix,) = [s for s in m.steps if s.kind is StepKind.CORRECTION]
    assert fix.kept and fix.after["angle_mean_deg"] < 0.6 * fix.before["angle_mean_deg"]
    assert m.refine is not None and m.refine.energy_end < 0.95 * m.refine.energy_start


def test_mean_error_refinement_lowers_the_mean_and_says_so(spot):
    mf, mapper, _, m = spot
    (step,) = [s for s in m.steps if s.kind is StepKind.MEAN_ERROR_REFINEMENT]
    before, after = step.before["angle_mean_deg"], step.after["angle_mean_deg"]
    assert step.kept and after < 0.97 * before  # measured 3.121 -> 2.967
    assert m.distortion()["angle_mean"] == pytest.approx(after, rel=1e-3)
    assert step_line(step.to_dict()).startswith(
        f"mean-error refinement: {step.iterations} steps, mean angle error {before:.4g} -> "
    )
    assert not any(s.kind is StepKind.MEAN_ERROR_REFINEMENT for s in mapper.map(refine_iterations=0).steps)


def test_refinement_removes_the_puncture_artefact(spot):
    mf, _, paper, m = spot
    ring = np.any(np.isin(mf.F, mf.F[paper.puncture_face]), axis=1)
    assert angle_distortion(mf.V, paper.S, mf.F)[ring].max() > 30
    assert angle_distortion(mf.V, m.S, mf.F)[ring].max() < 12  # measured 10.8 (7.4 in the angle gauge)


def test_refinement_never_flips_and_lowers_the_energy():
    V, F = gallery.bumpy_sphere(3)
    p = sphere_map(V, F, method="paper")
    theta0 = corner_angles(V, F)
    S, info = refine_angles(V, F, p.S, iterations=15)
    assert flipped_faces(S, F).size == 0
    assert angle_energy(S, F, theta0)[0] == pytest.approx(info.energy_end)
    assert info.energy_end < 0.1 * info.energy_start and info.iterations <= 15


def test_refinement_tells_its_progress_after_each_step():
    V, F = gallery.bumpy_sphere(3)
    p = sphere_map(V, F, method="paper")
    told: list[int] = []
    S, info = refine_angles(V, F, p.S, iterations=7, progress=told.append)
    S2, _ = refine_angles(V, F, p.S, iterations=7)
    assert info.iterations > 0 and told == list(range(1, info.iterations + 1))
    assert np.array_equal(S, S2)  # (progress does not change the map)


def test_refinement_refuses_a_folded_start():
    V, F = gallery.icosphere(2)
    S = V.copy()
    S[0] = -S[0]
    with pytest.raises(ValueError, match="flipped"):
        refine_angles(V, F, S)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_repair_untangles_folded_patches(seed):
    V, F = gallery.bumpy_sphere(3)
    S = sphere_map(V, F, method="paper").S.copy()
    rng = np.random.default_rng(seed)
    bad = rng.choice(len(V), 5, replace=False)
    # push each chosen vertex across its neighbours: its one-ring folds
    for v in bad:
        nb = np.unique(F[np.any(F == v, axis=1)])
        S[v] = S[v] + 2.5 * (S[nb[nb != v][0]] - S[v])  # beyond a neighbour
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    before = flipped_faces(S, F).size
    assert before > 0
    S2, info = repair_flips(V, F, S)
    assert info.flipped_before == before and info.flipped_after == 0
    assert flipped_faces(S2, F).size == 0 and degree(S2, F) == pytest.approx(1.0, abs=1e-9)
    far = np.setdiff1d(np.arange(len(V)), np.unique(F[np.any(np.isin(F, bad), axis=1)]))
    assert np.mean(np.all(S2[far] == S[far], axis=1)) > 0.5  # only a patch moved


def test_repair_counts_what_is_left_as_a_full_recount_does():
    # Many folds, several rounds (the repair counts flips on the patches' faces only)
    V, F = gallery.bumpy_sphere(3)
    S = sphere_map(V, F, method="paper").S.copy()
    for v in np.random.default_rng(3).choice(len(V), 40, replace=False):
        nb = np.unique(F[np.any(F == v, axis=1)])
        S[v] = S[v] + 4.5 * (S[nb[nb != v][0]] - S[v])
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    for rings in (0, 64):  # (0: no patch may be tried, all flips are left)
        S2, info = repair_flips(V, F, S, max_rings=rings)
        assert info.flipped_before == flipped_faces(S, F).size > 40
        assert info.flipped_after == flipped_faces(S2, F).size == (info.flipped_before if rings == 0 else 0)


def test_folded_paper_map_is_repaired_and_said(monkeypatch):
    # Force a folded start through the public path: the default method must repair and say so.
    import conformap.maps.stages as stages

    V, F = gallery.bumpy_sphere(3)
    real = stages.inverse_stereographic

    def folding(z):
        S = real(z)
        if len(S) == len(V):
            v = 17
            nb = np.unique(F[np.any(F == v, axis=1)])
            S[v] = S[v] + 2.5 * (S[nb[nb != v][0]] - S[v])
            S[v] /= np.linalg.norm(S[v])
        return S

    monkeypatch.setattr(stages, "inverse_stereographic", folding)
    m = SphereMapper(V, F).map()
    monkeypatch.undo()
    assert m.repair is not None and m.repair.flipped_before > 0 and m.repair.flipped_after == 0
    assert [line for line in step_lines(m.to_dict()["steps"]) if line.startswith("flip repair: ")]
    assert m.distortion()["flipped"] == 0


def test_area_normalisation_lowers_log_area_and_stays_conformal(spot):
    mf, mapper, _, m = spot
    a = mapper.map(normalize="area")
    A = face_areas(mf.V, mf.F)
    la_m, la_a = log_area_objective(m.S, mf.F, A), log_area_objective(a.S, mf.F, A)
    # Measured: the default 2.19 (2.80 in the angle gauge), area normalised 1.88; LaPy's map + its
    # mobius_area_correction_spherical: 2.115 at 3.24 deg mean angle error.
    assert la_a < 0.9 * la_m and la_a < 0.95 * 2.115
    d = a.distortion()
    assert d["flipped"] == 0 and d["degree"] == pytest.approx(1.0, abs=1e-9)
    # (it costs angle: measured 3.02 deg mean against the default's 2.72, LaPy's corrected 3.24)
    assert d["angle_mean"] < m.distortion()["angle_mean"] + 0.4 and d["angle_mean"] < 3.24
    assert a.normalize == "area" and any(s.kind is StepKind.AREA_NORMALISATION for s in a.steps)
    (step,) = [s for s in a.steps if s.kind is StepKind.AREA_REFINEMENT]
    assert step.kept and not step_line(step.to_dict()).endswith("not kept")
    assert step.after["log_area_mean_abs"] < step.before["log_area_mean_abs"]
    # with poles only the dilation is free: no area refinement, and the north vertex stays on the pole
    p = mapper.map(normalize="area", north=0)
    assert not any(s.kind is StepKind.AREA_REFINEMENT for s in p.steps)
    np.testing.assert_allclose(p.S[0], [0, 0, 1], atol=1e-12)


def test_area_normalisation_keeps_chosen_poles():
    V, F = gallery.ellipsoid((1.0, 0.7, 0.4), 3)
    m = sphere_map(V, F, north=3, normalize="area")
    np.testing.assert_allclose(m.S[3], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(m.S[m.poles[1]], [0, 0, -1], atol=1e-12)


def test_unknown_normalize_is_refused():
    V, F = gallery.octahedron()
    with pytest.raises(ValueError, match="normalize"):
        sphere_map(V, F, normalize="volume")
    with pytest.raises(ValueError, match="literal_orientation"):
        SphereMapper(V, F).map(literal_orientation=True)


@pytest.mark.parametrize("method", ["conformal", "paper"])
def test_north_pole_at_a_surface_point(method):
    V, F = gallery.bumpy_sphere(3)
    face, bary = 40, np.array([0.2, 0.5, 0.3])
    point = bary @ V[F[face]]
    m = sphere_map(V, F, north_point=point, method=method)
    assert m.north_point[0] == face
    np.testing.assert_allclose(m.north_point[1], bary, atol=1e-9)
    image = bary @ m.S[F[face]]
    np.testing.assert_allclose(image / np.linalg.norm(image), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(m.S[m.poles[1]], [0, 0, -1], atol=1e-12)
    assert m.distortion()["flipped"] == 0
    # a vertex given as a point is the same as the vertex itself
    v = int(F[face, 1])
    a, b = sphere_map(V, F, north=v, method=method), sphere_map(V, F, north_point=V[v], method=method)
    np.testing.assert_allclose(a.S, b.S, atol=1e-9 if method == "paper" else REFINED_ATOL)
    with pytest.raises(ValueError, match="not both"):
        sphere_map(V, F, north=v, north_point=V[v])


def test_cli_north_point(tmp_path, capsys):
    import json

    from conformap.cli import main

    path = DATA / "spot.obj"
    mf = read_mesh(path)
    x = mf.V[mf.F[100]].mean(axis=0)
    assert main(["map", str(path), "--north-point", *map(str, x), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["north_point"]["face"] == 100 and rep["distortion"]["flipped"] == 0


# Named meshes in tests/data: (file, mean bound, max bound). Measured with the default method:
# spot 3.25 / 16.6 deg, david_choi 0.90 / 13.2; LaPy 1.7 (Choi-Lam-Lui, relaxed zero-area check):
# spot 3.31 / 19.0, david_choi 0.91 / 15.4; the paper's map: 6.00 / 53.6 and 2.42 / 47.0.
NAMED = [("spot.obj", 3.31, 19.0), ("david_choi.obj", 0.91, 15.4)]


@pytest.mark.parametrize("name, mean_bound, max_bound", NAMED)
def test_named_mesh_degree_flips_and_angle_bounds(name, mean_bound, max_bound):
    mf = read_mesh(DATA / name)
    mapper = SphereMapper(mf.V, mf.F)
    for normalize in ("median", "area"):
        d = mapper.map(normalize=normalize).distortion()
        assert d["degree"] == pytest.approx(1.0, abs=1e-9)
        assert d["flipped"] == 0
        assert d["angle_mean"] < mean_bound and d["angle_max"] < max_bound


def test_refine_iterations_bounds_the_work():
    V, F = gallery.bumpy_sphere(3)
    mapper = SphereMapper(V, F)
    full, none = mapper.map(), mapper.map(refine_iterations=0)
    assert none.refine is None and full.refine.iterations > 0
    assert not [s for s in none.steps if s.iterations]
    assert none.distortion()["flipped"] == 0
    # (none has the puncture correction and the angle gauge: measured 0.90 deg, refined 0.80)
    assert full.distortion()["angle_mean"] < 0.95 * none.distortion()["angle_mean"]
    with pytest.raises(ValueError, match="refine_iterations"):
        mapper.map(refine_iterations=-1)
    # the one-call function passes the budget through
    # (to rounding: the angle gauge still runs, and old numpy sums differently by memory alignment)
    np.testing.assert_allclose(sphere_map(V, F, refine_iterations=0).S, none.S, atol=1e-9)


def _with_slivers(V, F, faces, t=0.002):
    """Split each chosen face 1-to-3 at a point next to one edge: two near-degenerate triangles each."""
    V, out = list(V), []
    chosen = set(int(f) for f in faces)
    for f, (a, b, c) in enumerate(F):
        if f not in chosen:
            out.append([a, b, c])
            continue
        p = len(V)
        V.append((0.5 - t / 2) * V[a] + (0.5 - t / 2) * V[b] + t * V[c])
        out += [[a, b, p], [b, c, p], [c, a, p]]
    return np.array(V), np.array(out)


def test_default_is_bijective_on_a_mesh_full_of_slivers():
    V, F = gallery.bumpy_sphere(3)
    V2, F2 = _with_slivers(V, F, np.random.default_rng(3).choice(len(F), 150, replace=False))
    angles = np.degrees(corner_angles(V2, F2))
    assert angles.max() > 179.0  # the slivers are there
    mapper = SphereMapper(V2, F2)
    paper, repaired, m = mapper.map(method="paper"), mapper.map(refine_iterations=0), mapper.map()
    assert paper.distortion()["flipped"] > 20  # the paper's map folds around the slivers
    d = m.distortion()
    assert d["flipped"] == 0 and d["degree"] == pytest.approx(1.0, abs=1e-9)
    (fix,) = [s for s in m.steps if s.kind is StepKind.CORRECTION]
    assert m.repair.flipped_before == fix.detail["flipped"] > 0 and m.repair.flipped_after == 0
    # Measured: paper 3.8 deg mean (73 flipped), repaired 9.9, refined 4.3 (7.1 before steps cut
    # short by a sliver about to flip went on with that sliver's corners held still). Near the
    # folded map's mean, not below it: on 9 of 12 such meshes (seeds 0-5, bumpy_sphere(3) and (4))
    # the refined map's mean is above the folded one's (bumpy_sphere(3): 3.3-4.3 against 3.6-4.2),
    # and which seed comes out worst moves with every change to the refinement.
    assert d["angle_mean"] < 0.5 * repaired.distortion()["angle_mean"]
    assert d["angle_mean"] < 1.15 * paper.distortion()["angle_mean"]


def test_orientation_cubic_is_the_determinant_along_the_step():
    from conformap.refine.spaces import _orientation_cubic

    rng = np.random.default_rng(5)
    S, F = gallery.icosphere(2)
    D = 0.3 * rng.normal(size=S.shape)
    c = _orientation_cubic(S, D, F)
    for t in (0.0, 0.4, 1.0, 2.5):
        Q = S + t * D
        det = np.einsum("ij,ij->i", Q[F[:, 0]], np.cross(Q[F[:, 1]], Q[F[:, 2]]))
        np.testing.assert_allclose(c[0] + t * (c[1] + t * (c[2] + t * c[3])), det, rtol=1e-9, atol=1e-12)
    assert (c[0] > 0).all()  # outward icosphere


@pytest.mark.parametrize("loss", [None, "abs"])
def test_angle_energy_gradient_matches_finite_differences(loss):
    def smoothed_abs(e, eps=1e-2):
        r = np.sqrt(e * e + eps * eps)
        return r - eps, e / r

    fn = smoothed_abs if loss else None
    V, F = gallery.bumpy_sphere(1)
    S = sphere_map(V, F, method="paper").S
    theta0 = corner_angles(V, F)
    E, G, _, _ = angle_energy(S, F, theta0, gradient=True, loss=fn)
    rng = np.random.default_rng(0)
    D = rng.normal(size=S.shape)
    h = 1e-6
    Ep = angle_energy(S + h * D, F, theta0, loss=fn)[0]
    Em = angle_energy(S - h * D, F, theta0, loss=fn)[0]
    assert (Ep - Em) / (2 * h) == pytest.approx(float(np.sum(G * D)), rel=1e-5)
    if loss:  # with a small eps the smoothed |e| sums to the total absolute corner error
        total = np.abs(corner_angles(S, F) - theta0).sum()
        E_small = angle_energy(S, F, theta0, loss=lambda e: smoothed_abs(e, 1e-7))[0]
        assert E_small == pytest.approx(total, rel=1e-3)


def test_cli_map_defaults_to_the_api_default(capsys):
    """`conformap map` without --normalize gives the API's default map (angle gauge), not a median one."""
    from conformap.cli import main

    path = DATA / "spot.obj"
    assert main(["map", str(path), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    mf = read_mesh(path)
    d = sphere_map(mf.V, mf.F).distortion()
    assert rep["normalize"] == "angle" and rep["method"] == "conformal"
    assert rep["distortion"]["angle_mean"] == pytest.approx(d["angle_mean"], rel=REFINED_RTOL)


def _compiled_kernels():
    """The kernels module, or a skip where numba is missing or switched off."""
    import conformap._compiled.kernels as kernels

    if kernels.load() is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    return kernels


@pytest.mark.parametrize("mean_error, threads", [(False, 1), (True, 1), (False, 3), (True, 3)])
def test_compiled_kernels_match_numpy(mean_error, threads, monkeypatch):
    kernels = _compiled_kernels()
    from conformap.refine.energies import angle_energy, mean_error_loss
    from conformap.refine.spaces import _orientation_cubic

    S, F = gallery.icosphere(3)
    rng = np.random.default_rng(1)
    P = S + 0.02 * rng.normal(size=S.shape)
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    D = 0.1 * rng.normal(size=S.shape)
    th = corner_angles(*gallery.bumpy_sphere(3))[: len(F)]
    loss = mean_error_loss(0.05) if mean_error else None
    E0, G0, det0, c0 = angle_energy(P, F, th, gradient=True, loss=loss, backend=NUMPY)
    cubic0 = _orientation_cubic(P, D, F)  # (no kernels: numpy)
    compiled = Backend(kernels.load(), every_size=True)  # (the kernels on a mesh of any size)
    calls, summed = [], kernels.angle_loss_threaded
    monkeypatch.setattr(kernels, "angle_loss_threaded", lambda *a: calls.append(1) or summed(*a))
    monkeypatch.setattr(kernels, "THREAD_FACES", 0)  # (in threads, each summing a slice of the faces)
    monkeypatch.setattr(kernels, "threads", lambda: threads)
    E1, G1, det1, c1 = angle_energy(P, F, th, gradient=True, loss=loss, backend=compiled)
    assert calls and E1 == pytest.approx(E0, rel=1e-12)
    np.testing.assert_allclose(G1, G0, rtol=0, atol=1e-12 * np.abs(G0).max())
    np.testing.assert_allclose(det1, det0, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(c1, c0, rtol=1e-12)
    np.testing.assert_allclose(_orientation_cubic(P, D, F, kernels.load()), cubic0, rtol=1e-12, atol=1e-18)
    assert angle_energy(P, F, th, loss=loss, backend=compiled)[1] is None
    assert angle_energy(P, F, th, gradient=True, loss=loss, backend=NUMPY)[0] == E0  # (numpy's sums exactly)
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")  # (the environment's switch, read where a backend is resolved)
    assert resolve_backend().kernels is None


def test_kernels_as_plain_python_match_numpy():
    # the kernels' source, run uncompiled (so this holds without numba too), on a small mesh
    from conformap._compiled import kernels as _kernels
    from conformap.refine.energies import angle_energy, mean_error_loss
    from conformap.refine.spaces import _orientation_cubic

    S, F = gallery.icosphere(1)
    rng = np.random.default_rng(2)
    P = S + 0.05 * rng.normal(size=S.shape)
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    th = corner_angles(S, F) + 0.01 * rng.normal(size=F.shape)
    for loss in (None, mean_error_loss(0.1)):
        E0, G0, det0, c0 = angle_energy(P, F, th, gradient=True, loss=loss)
        G, det, c2 = np.zeros_like(P), np.empty(len(F)), np.empty(len(F))
        spec = (0, 0.2, 0.0, 0.0) if loss is None else loss.spec
        E = _kernels.angle_loss(P, F, th, *spec, True, G, det, c2)
        assert E == pytest.approx(E0, rel=1e-12)
        np.testing.assert_allclose(G, G0, atol=1e-12 * np.abs(G0).max())
        np.testing.assert_allclose(det, det0, rtol=1e-12)
        np.testing.assert_allclose(c2, c0, rtol=1e-12)
    D = rng.normal(size=S.shape)
    out = np.empty((4, len(F)))
    _kernels.orientation_cubic(P, D, F, out)
    np.testing.assert_allclose(out, _orientation_cubic(P, D, F), rtol=1e-12, atol=1e-15)


def _step_parts(P, X, D, k=None):
    from conformap.refine.spaces import SPHERE, _all_keep_orientation, _axpy, _mobius_free, _orientation_cubic, _tangent

    Y = X.copy()
    _axpy(-0.3, D, Y, k)
    cubic = _orientation_cubic(P, D, gallery.icosphere(3)[1], k)
    return (_tangent(X, P, k), _mobius_free(X, P, k), SPHERE.retract(P, 0.7, D, k), Y,
            [_all_keep_orientation(cubic, t, k) for t in (1e-3, 1.0, 50.0)])  # fmt: skip


@pytest.mark.parametrize("fortran", [False, True])
def test_vertex_kernels_match_numpy(fortran, monkeypatch):
    # the step's tangent projection, Moebius-free projection, retraction, axpy and the
    # orientation test, compiled (arrays in either memory order) and in numpy
    kernels = _compiled_kernels()

    S, F = gallery.icosphere(3)
    rng = np.random.default_rng(4)
    P = S + 0.002 * rng.normal(size=S.shape)  # (no triangle flipped)
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    X, D = rng.normal(size=S.shape), 0.05 * rng.normal(size=S.shape)
    if fortran:
        X, D = np.asfortranarray(X), np.asfortranarray(D)
    want = _step_parts(P, X, D)
    got = _step_parts(P, X, D, kernels.load())
    for a, b in zip(got[:4], want[:4], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())
    assert got[4] == want[4] and want[4][0] and not want[4][2]  # (both answers occur)


def test_geometry_kernels_match_numpy(monkeypatch):
    # solid angles (flips, degree), corner products (angles, cotangents) and face areas, compiled and
    # in numpy, on a map with flipped and collapsed triangles
    kernels = _compiled_kernels()
    from conformap.mesh.distortion import solid_angles
    from conformap.mesh.geometry import corner_products

    V, F = gallery.bumpy_sphere(3)
    rng = np.random.default_rng(6)
    S = V + 0.05 * rng.normal(size=V.shape)
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    S[F[0, 1]] = S[F[0, 0]]  # (a collapsed triangle)
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    want = solid_angles(S, F), *corner_products(V, F), face_areas(S, F), face_areas(V, F)
    monkeypatch.setenv("CONFORMAP_NUMBA", "1")
    monkeypatch.setattr(kernels, "MIN_FACES", 0)
    got = solid_angles(S, F), *corner_products(V, F), face_areas(S, F), face_areas(V, F)
    assert want[3][0] == got[3][0] == 0.0  # (the collapsed triangle's area)
    assert (want[0] <= 0).sum() > 1 and want[0][0] == 0
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(got[0] <= 0, want[0] <= 0)


def test_an_error_in_a_loss_thread_is_raised_not_summed(monkeypatch):
    from types import SimpleNamespace

    from conformap._compiled import kernels as _kernels

    calls = []

    def angle_loss(P, F, theta0, *rest):
        calls.append(len(F))
        if theta0[0, 0] > 0:  # (the second slice: a worker thread's, not the caller's)
            raise FloatingPointError("in a worker thread")
        return 1.0

    monkeypatch.setattr(_kernels, "threads", lambda: 2)
    monkeypatch.setattr(_kernels, "THREAD_FACES", 0)
    F = np.zeros((10, 3), dtype=np.int64)
    P, G, det, c2 = np.zeros((3, 3)), np.zeros((3, 3)), np.empty(10), np.empty(10)
    theta0 = np.repeat(np.arange(10.0)[:, None], 3, axis=1)
    args = (P, F, theta0, (0, 0.2, 0.0, 0.0), True, G, det, c2)
    with pytest.raises(FloatingPointError, match="worker thread"):
        _kernels.angle_loss_threaded(SimpleNamespace(angle_loss=angle_loss), *args)
    assert sorted(calls) == [5, 5]


def test_vertex_kernels_as_plain_python_match_numpy():
    from conformap._compiled import kernels as _kernels
    from conformap.refine.spaces import _mobius_free, _tangent

    S, _ = gallery.icosphere(1)
    rng = np.random.default_rng(5)
    X = rng.normal(size=S.shape)
    out = np.empty_like(S)
    _kernels.tangent(X, S, out)
    np.testing.assert_allclose(out, _tangent(X, S), atol=1e-14)
    _kernels.retract(S, 0.5, X, out)
    np.testing.assert_allclose(out, (S + 0.5 * X) / np.linalg.norm(S + 0.5 * X, axis=1, keepdims=True), atol=1e-14)
    sums = np.empty(18)
    _kernels.gauge_sums(X, S, sums)
    np.testing.assert_allclose(sums[:9].reshape(3, 3), S.T @ S, atol=1e-12)
    np.testing.assert_allclose(sums[12:15], np.cross(X, S).sum(axis=0), atol=1e-12)
    np.testing.assert_allclose(sums[15:], _tangent(X, S).sum(axis=0), atol=1e-12)
    rot, dil = rng.normal(size=3), rng.normal(size=3)
    _kernels.gauge_apply(X, S, rot, dil, out)
    want = X - np.cross(S, rot) - (dil - (S @ dil)[:, None] * S)
    np.testing.assert_allclose(out, want, atol=1e-12)
    assert np.abs(_mobius_free(_tangent(X, S), S)).max() > 0
    Y = X.copy()
    _kernels.axpy(2.0, S, Y)
    np.testing.assert_allclose(Y, X + 2.0 * S, atol=1e-14)


def test_steps_are_free_of_the_moebius_motions():
    from conformap.refine.spaces import _mobius_free, _tangent

    rng = np.random.default_rng(3)
    P = rng.normal(size=(500, 3))
    P[:, 2] = np.abs(P[:, 2])  # a lopsided cloud: the six fields are far from orthogonal
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    X = _tangent(rng.normal(size=P.shape), P)
    Y = _mobius_free(X, P)
    fields = [np.cross(P, e) for e in np.eye(3)] + [_tangent(np.broadcast_to(e, P.shape), P) for e in np.eye(3)]
    A = np.stack([f.ravel() for f in fields], axis=1)
    assert np.abs(A.T @ Y.ravel()).max() < 1e-10 * np.abs(X).max()  # orthogonal to all six
    c, *_ = np.linalg.lstsq(A, (X - Y).ravel(), rcond=None)  # and X - Y lies in their span
    assert np.abs(A @ c - (X - Y).ravel()).max() < 1e-10 * np.abs(X).max()


def test_plain_steps_give_way_to_lbfgs_after_max_plain_even_while_they_gain_much(monkeypatch):
    # the paper's map of a bumpy sphere: plain preconditioned steps gain more than QN_SWITCH for
    # 6 steps (the last 1.1%), but with max_plain (fast's) the L-BFGS directions take over after that many
    from conformap.maps.options import QUALITY_MAX_PLAIN
    from conformap.refine import descent as refine

    V, F = gallery.bumpy_sphere(3)
    m = sphere_map(V, F, method="paper")
    pairs, direction = [], refine._lbfgs_direction
    monkeypatch.setattr(refine, "_lbfgs_direction", lambda G, W, history, *a: pairs.append(len(history)) or
                        direction(G, W, history, *a))  # fmt: skip
    firsts = []
    for max_plain in (None, QUALITY_MAX_PLAIN["fast"]):
        pairs.clear()
        S2, info = refine.refine_angles(m.V, m.F, m.S, iterations=8, max_plain=max_plain)
        firsts.append(next(k for k, count in enumerate(pairs) if count))  # (the first step on L-BFGS pairs)
        assert pairs[0] == 0 and info.energy_end < 0.02 * info.energy_start and not flipped_faces(S2, m.F).size
    assert firsts == [7, 3]


def test_the_passes_of_a_map_share_one_preconditioner(spot, monkeypatch):
    # balanced runs three refinement passes; each refactorises the one preconditioner in place
    # (CHOLMOD keeps its ordering and analysis), none builds its own
    from conformap.refine import preconditioner as refine

    mf, mapper, _, _ = spot
    built = []

    class Counting(refine.SPDFactor):
        def __init__(self, *args, **kw):
            built.append(args[1] if len(args) > 1 else kw.get("what"))
            super().__init__(*args, **kw)

    monkeypatch.setattr(refine, "SPDFactor", Counting)
    m = mapper.map(quality="balanced")
    passes = [
        s
        for s in m.steps
        if s.kind in (StepKind.ANGLE_REFINEMENT, StepKind.GAUGE_REFINEMENT, StepKind.MEAN_ERROR_REFINEMENT)
    ]
    assert len(passes) >= 2
    assert built.count("the refinement's preconditioner") == 1


@pytest.mark.parametrize("compiled", [False, True])
def test_a_later_trial_taken_comes_with_its_gradient_where_it_is_cheap(compiled, monkeypatch):
    # (the line search: a first trial too long for Armijo, the second taken; with the compiled
    # kernels every trial is evaluated with its gradient, in numpy only the first)
    import functools

    from conformap.refine.descent import _line_search, _Problem
    from conformap.refine.spaces import SPHERE, _orientation_cubic, _tangent

    backend = Backend(_compiled_kernels().load(), every_size=True) if compiled else NUMPY
    S, F = gallery.icosphere(3)
    P = S + 0.01 * np.random.default_rng(1).normal(size=S.shape)
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    th = corner_angles(S, F)
    E, G, _, _ = angle_energy(P, F, th, gradient=True)
    d = _tangent(-G, P)
    d *= 0.1 / np.abs(d).max()
    energy = functools.partial(angle_energy, F=F, theta0=th, backend=backend)
    problem = _Problem(F, energy, None, SPHERE, None, backend.faces(len(F)), backend.points(len(P)))
    found, blocked = _line_search(P, d, float(np.sum(G * d)), 1.0, E, problem, _orientation_cubic(P, d, F))
    Q, E2, step, G2, _ = found
    assert step == 0.5 and not blocked and E2 < E
    if compiled:
        np.testing.assert_allclose(G2, angle_energy(Q, F, th, gradient=True)[1], rtol=0, atol=1e-12 * np.abs(G2).max())
    else:
        assert G2 is None


def test_a_pass_of_k_steps_solves_k_times(spot, monkeypatch):
    # one preconditioner solve a step, done when the step needs it: the step after the last
    # one is never taken, so its solve is not made (a pass of k steps made k + 1)
    from conformap.linalg import solve

    mf, _, paper, _ = spot
    S, _ = repair_flips(mf.V, paper.F, paper.S)
    solves = []
    original = solve.SPDFactor.solve
    monkeypatch.setattr(solve.SPDFactor, "solve", lambda self, b: solves.append(b.shape) or original(self, b))
    S2, info = refine_angles(mf.V, paper.F, S, iterations=6)
    assert info.iterations == 6 and info.stopped == "iterations"  # (no retry or race: the count is the pass's)
    assert len(solves) == 6
    assert len(flipped_faces(S2, paper.F)) == 0 and info.energy_end < info.energy_start


def _drag(S, F):
    """``S`` with vertex 0 dragged most of the way towards a neighbour, across its triangles (none flips)."""
    S = S.copy()
    S[0] = S[0] + 0.8 * (S[F[F[:, 0] == 0][0, 1]] - S[0])
    S[0] /= np.linalg.norm(S[0])
    return S


def _hot_spot():
    """A map of a bumpy sphere dragged (:func:`_drag`) so its corners at vertex 0 are off by far more
    than the polish's threshold."""
    V, F = gallery.bumpy_sphere(3)
    S = _drag(sphere_map(V, F).S, F)
    assert flipped_faces(S, F).size == 0
    return V, F, S


def test_polish_lowers_the_worst_corner_and_moves_its_patch_alone():
    V, F, S = _hot_spot()
    before = angle_distortion(V, S, F)
    bad = before.max(axis=1) > POLISH_DEGREES
    S2, info = polish_worst(V, F, S)
    after = angle_distortion(V, S2, F)
    assert info.kept and info.faces == int(bad.sum()) > 0
    assert after.max() < 0.1 * before.max()  # measured 46.8 -> 3.3 degrees
    assert info.max_before == pytest.approx(before.max()) and info.max_after == pytest.approx(after.max())
    assert after.mean() <= (1 + POLISH_MEAN_SLACK) * before.mean()
    assert flipped_faces(S2, F).size == 0 and np.abs(np.linalg.norm(S2, axis=1) - 1).max() < 1e-12
    # only vertices within POLISH_RINGS edge rings of the faces over the threshold move
    patch = np.zeros(len(V), dtype=bool)
    patch[F[bad].ravel()] = True
    for _ in range(POLISH_RINGS):
        patch[F[patch[F].any(axis=1)].ravel()] = True
    moved = np.any(S2 != S, axis=1)
    assert moved.any() and not (moved & ~patch).any() and info.vertices == int(patch.sum())


def test_polish_leaves_a_map_without_outliers_or_gain_as_it_is(monkeypatch):
    V, F = gallery.bumpy_sphere(3)
    S = sphere_map(V, F).S
    S2, info = polish_worst(V, F, S)
    assert S2 is S and info.faces == 0 and not info.kept
    # nor a patch of more than half the mesh (a whole-mesh pass's work, not a polish)
    S2, info = polish_worst(V, F, S, threshold=0.0)
    assert S2 is S and info.faces == len(F) and info.vertices == 0 and not info.kept
    # a polish that would raise the mean at all (here: unless it lowered it by the whole map's) is not kept
    V, F, S = _hot_spot()
    monkeypatch.setattr(refine.polish, "POLISH_MEAN_SLACK", -1.0)
    S2, info = polish_worst(V, F, S)
    assert S2 is S and info.faces > 0 and info.vertices > 0 and not info.kept
    assert info.max_after == info.max_before


def test_a_patch_refines_inside_its_held_border():
    V, F, S = _hot_spot()
    held = np.ones(len(V), dtype=bool)
    held[F[F[:, 0] == 0].ravel()] = False
    slot = refine.PreconditionerSlot(held=held)
    S2, info = refine_angles(V, F, S, iterations=10, space=refine.PatchSpace(held), preconditioner=slot)
    assert np.array_equal(S2[held], S[held]) and info.energy_end < 0.5 * info.energy_start
    # the preconditioner is the free vertices' Dirichlet problem: identity rows and columns where held
    K = slot.factor.matrix.toarray()
    h = np.flatnonzero(held)
    assert np.array_equal(K[np.ix_(h, h)], np.eye(len(h))) and not K[np.ix_(h, ~held)].any()


def test_a_map_polishes_its_worst_corners_and_says_so(monkeypatch):
    V, F = gallery.bumpy_sphere(3)
    plain = sphere_map(V, F)
    assert not any(s.kind is StepKind.POLISH for s in plain.steps)  # (its worst corner: 2 degrees)
    # a hot spot left by the refinement passes (here: made after the last one) is polished away
    last = sphere.mean_error_stage

    def dragged(ctx, S, iterations):
        return _drag(last(ctx, S, iterations)[0], F), []

    monkeypatch.setattr(sphere, "mean_error_stage", dragged)
    m = sphere_map(V, F)
    (step,) = [s for s in m.steps if s.kind is StepKind.POLISH]
    assert step.kept and step_line(step.to_dict()).startswith(
        f"worst-corner polish: {step.detail['faces']} faces off by more than 40"
    )
    assert step.before["angle_max_deg"] > 40 > 5 > step.after["angle_max_deg"]
    assert m.distortion()["angle_max"] < 5 and m.distortion()["flipped"] == 0
    assert not any(s.kind is StepKind.POLISH for s in sphere_map(V, F, refine_iterations=0).steps)


def test_a_map_with_too_many_bad_corners_for_a_patch_says_so(monkeypatch):
    # faces over the threshold whose patch would hold more than half the mesh are left to the passes
    V, F = gallery.bumpy_sphere(3)
    monkeypatch.setattr(stages, "POLISH_DEGREES", 0.0)
    (step,) = [s for s in sphere_map(V, F).steps if s.kind is StepKind.POLISH]
    assert not step.kept and step.detail["faces"] == len(F) and step.detail["vertices"] == 0
    assert step_line(step.to_dict()) == (
        f"worst-corner polish: {len(F)} faces off by more than 0 deg, too many for a patch of their own; not polished"
    )


def _two_loop_case():
    """A preconditioner of icosphere(3)'s pattern and five L-BFGS pairs (s, y, 1 / y.s, K^-1 y)."""
    from conformap.linalg.factor import SPDFactor
    from conformap.linalg.laplacian import LowerPattern, cotangents

    S, F = gallery.icosphere(3)
    rng = np.random.default_rng(8)
    lu = SPDFactor.from_lower(LowerPattern(F, len(S)).lower(cotangents(S, F) + 0.1, 1e-3))
    history = []
    for _ in range(5):
        s, y = rng.normal(size=S.shape), rng.normal(size=S.shape)
        y += 3.0 * lu.matrix @ s  # (positive curvature)
        history.append((s, y, 1.0 / float(np.sum(s * y)), lu.solve(y)))
    G = rng.normal(size=S.shape)
    return G, lu.solve(G), history, lu


@pytest.mark.parametrize("scaling", ["bb1", "bb2"])
def test_two_loop_compiled_matches_numpy(scaling, monkeypatch):
    # the L-BFGS direction with each pair in one compiled pass (and bb1's s.K s from K's lower
    # triangle) against numpy's dot products and updates; a column slice as a pair's K^-1 y (as a
    # joint solve gives them) goes to numpy, the same direction
    kernels = _compiled_kernels()
    from conformap.refine.descent import _lbfgs_direction

    G, W, history, lu = _two_loop_case()
    want = _lbfgs_direction(G, W, history, lu, scaling)  # (no kernels: numpy)
    s = history[-1][0]
    assert lu.quadratic(s) == pytest.approx(float(np.sum(s * (lu.matrix @ s))))
    assert lu.quadratic(s, kernels.load()) == pytest.approx(lu.quadratic(s), rel=1e-12)
    got = _lbfgs_direction(G, W, history, lu, scaling, kernels.load())
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert not np.allclose(got, W, atol=1e-3 * np.abs(W).max())  # (the pairs did change the direction)
    sliced = np.hstack([history[0][3], history[0][3]])[:, :3]
    assert not sliced.flags.c_contiguous
    history[0] = (*history[0][:3], sliced)
    again = _lbfgs_direction(G, W, history, lu, scaling, kernels.load())
    np.testing.assert_allclose(again, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_two_loop_kernels_as_plain_python_match_numpy():
    from conformap._compiled import kernels as _kernels

    G, W, history, lu = _two_loop_case()
    s, y, rho, Z = history[0]
    q, u = G.copy(), W.copy()
    a = _kernels.pair_back(s, y, Z, rho, q, u)
    assert a == pytest.approx(rho * np.sum(s * G), rel=1e-12)
    np.testing.assert_allclose(q, G - a * y, atol=1e-12)
    np.testing.assert_allclose(u, W - a * Z, atol=1e-12)
    r = W.copy()
    _kernels.pair_forward(y, s, rho, 0.3, r)
    np.testing.assert_allclose(r, W + (0.3 - rho * np.sum(y * W)) * s, atol=1e-12)
    L = lu.lower
    quadratic = _kernels.lower_quadratic(L.indptr, L.indices, L.data, s)
    assert quadratic == pytest.approx(np.sum(s * (lu.matrix @ s)), rel=1e-12)
