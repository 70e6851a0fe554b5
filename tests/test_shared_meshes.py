"""Acceptance on the real meshes of ../shared/meshes (skipped where that folder is absent)."""

import json

import numpy as np
import pytest

from _common import SHARED_INVALID, SHARED_SMOOTH, SHARED_VALID, shared_mesh
from conformap import SphereMapper, read_mesh
from conformap.cli import main
from conformap.maps.steps import StepKind
from conformap.mesh.distortion import degree, flipped_faces
from conformap.mesh.geometry import orientation
from conformap.mesh.stored import stored_sphere

#: Minutes of work on large meshes: left out of the README's test command, run by CI (-m slow).
pytestmark = [pytest.mark.shared, pytest.mark.slow]


@pytest.mark.parametrize("name", SHARED_VALID)
def test_valid_mesh_maps_with_degree_one(name):
    mf = read_mesh(shared_mesh(name))
    mapper = SphereMapper(mf.V, mf.F)
    m = mapper.map()
    assert not m.inward
    assert degree(m.S, m.F) == pytest.approx(1.0, abs=1e-6)
    assert np.abs(np.linalg.norm(m.S, axis=1) - 1.0).max() < 1e-12
    assert m.S.shape == mf.V.shape and np.array_equal(m.F, mf.F)
    flips = flipped_faces(m.S, m.F)
    d = m.distortion()
    assert d["flipped"] == flips.size  # reported honestly
    assert flips.size == 0  # the default method is bijective on every valid mesh
    assert d["angle_max"] < 100.0
    assert max(m.solve.residuals) < 1e-10
    # as a float32 file stores it (FreeSurfer, GIFTI, STL): flip-free with degree +1 on its own numbers
    for radius in (1.0, 100.0):
        stored = stored_sphere(m.S, m.F, radius)
        assert stored.flipped == 0 and np.array_equal(stored.P, stored.P.astype(np.float32))
        assert degree(stored.P / np.linalg.norm(stored.P, axis=1, keepdims=True), m.F) == pytest.approx(1.0, abs=1e-6)
    # the paper's map alone: the same with the paper's conjugate gradients
    p = mapper.map(method="paper")
    if name in SHARED_SMOOTH:
        assert flipped_faces(p.S, p.F).size == 0
    assert d["angle_mean"] < p.distortion()["angle_mean"]
    mc = SphereMapper(mf.V, mf.F, solver="cg").map(p.puncture_face, method="paper")
    assert np.abs(mc.S - p.S).max() < 1e-8
    # vertex order: the image of a vertex does not depend on where it sits in the file
    perm = np.random.default_rng(0).permutation(len(mf.V))
    m2 = SphereMapper(mf.V[perm], np.argsort(perm)[mf.F]).map(p.puncture_face, method="paper")
    np.testing.assert_allclose(m2.S, p.S[perm], atol=1e-8)


@pytest.mark.parametrize("name", ["cheburashka", "decimated_max", "decimated_knight", "spot", "screwdriver"])
def test_area_normalisation_stays_bijective_and_lowers_log_area(name):
    mf = read_mesh(shared_mesh(name))
    mapper = SphereMapper(mf.V, mf.F)
    m, a = mapper.map(), mapper.map(normalize="area")
    da = a.distortion()
    assert da["flipped"] == 0 and da["degree"] == pytest.approx(1.0, abs=1e-6)
    assert da["log_area_mean_abs"] <= m.distortion()["log_area_mean_abs"] + 1e-9


@pytest.mark.parametrize("name, error", sorted(SHARED_INVALID.items()))
def test_invalid_mesh_is_rejected_by_map_and_check(name, error, tmp_path, capsys):
    path = shared_mesh(f"invalid/{name}")
    out = tmp_path / "out.obj"
    assert main(["map", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"error: {error}:" in err and err.count("\n") == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []
    assert main(["check", str(path)]) == 1
    problems = [ln.strip() for ln in capsys.readouterr().out.splitlines() if ln.startswith("  ")]
    assert problems[0].startswith(f"{error}: ")  # same diagnosis as map, listed first
    assert main(["check", str(path), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["problems"][0]["error"] == error


@pytest.mark.parametrize("name", ["screwdriver", "decimated_max"])
def test_default_map_does_not_move_with_rounding(name, monkeypatch):
    # A few-ulp change of the start (as another CPU or BLAS would make) must not move the
    # default map's mean error beyond 2% (benchmarks/sensitivity.py: measured 0.38% and 0.00%;
    # before the gauge's search got exact slopes, 4.9% and 11.4%).
    import conformap.maps.stages as stages

    mf = read_mesh(shared_mesh(name))
    mapper = SphereMapper(mf.V, mf.F)
    real = stages.inverse_stereographic
    means = []
    for seed in (0, 1, 2):

        def perturbed(z, seed=seed):
            S = real(z)
            if seed:
                S = S * (1 + 4e-16 * np.random.default_rng(seed).standard_normal(S.shape))
                S /= np.linalg.norm(S, axis=1, keepdims=True)
            return S

        monkeypatch.setattr(stages, "inverse_stereographic", perturbed)
        means.append(mapper.map().distortion()["angle_mean"])
    assert (max(means) - min(means)) / min(means) < 0.02


def test_walled_quasi_newton_run_changes_scale(monkeypatch):
    # screwdriver's mean-error pass: bb1's scale is 2e11 times bb2's and every quasi-Newton step
    # was cut to 1e-11 of its length after five to seven energy evaluations (144 for 40 steps);
    # after five such steps in a row the pass goes on with bb2 (74 evaluations, the mean lower).
    import dataclasses

    import conformap.refine.descent as refine

    mf = read_mesh(shared_mesh("screwdriver"))
    real, calls = refine._line_search, []

    def counted(P, d, slope, step, E, problem, *args, **kwargs):
        def counting(Q, gradient=False):
            calls.append(1)
            return problem.energy(Q, gradient=gradient)

        return real(P, d, slope, step, E, dataclasses.replace(problem, energy=counting), *args, **kwargs)

    monkeypatch.setattr(refine, "_line_search", counted)
    m = SphereMapper(mf.V, mf.F).map()
    passes = (StepKind.ANGLE_REFINEMENT, StepKind.GAUGE_REFINEMENT, StepKind.MEAN_ERROR_REFINEMENT)
    steps = sum(s.iterations for s in m.steps if s.kind in passes)
    assert steps >= 20 and len(calls) < 2.5 * steps
    assert m.distortion()["angle_mean"] < 2.45 and m.distortion()["flipped"] == 0


@pytest.mark.parametrize(
    "name, fmt, quality",
    [
        ("brain_lh_white_fsaverage5", "lh.white", "balanced"),
        ("brain_lh_white_fsaverage5", "lh.white.surf.gii", "balanced"),
        ("brain_rh_white_pycortex_S1", "rh.white", "fast"),
        ("brain_rh_white_pycortex_S1", "rh.white.surf.gii", "fast"),
    ],
)
def test_brains_map_from_freesurfer_and_gifti_as_from_obj(name, fmt, quality, tmp_path):
    pytest.importorskip("nibabel", reason="nibabel (the neuro extra) is part of the test extra")
    from conformap import sphere_map, write_mesh

    mf = read_mesh(shared_mesh(name))
    path = write_mesh(tmp_path / fmt, mf.V, mf.F)
    brain = read_mesh(path)
    assert brain.format == ("gifti" if fmt.endswith(".gii") else "freesurfer")
    assert brain.meta["structure"] == ("CortexLeft" if fmt.startswith("lh") else "CortexRight")
    np.testing.assert_array_equal(brain.V, mf.V.astype(np.float32))
    m = sphere_map(brain.V, brain.F, quality=quality)
    d = m.distortion()
    assert d["degree"] == pytest.approx(1.0, abs=1e-9) and d["flipped"] == 0
    # the same map as from the same coordinates in memory (as an OBJ of them would give)
    same = sphere_map(mf.V.astype(np.float32).astype(float), mf.F, quality=quality)
    np.testing.assert_allclose(m.S, same.S, atol=1e-9)


@pytest.mark.parametrize("normalize", ["angle", "area"])
@pytest.mark.parametrize("name", ["brain_lh_white_fsaverage5", "brain_rh_white_pycortex_S1"])
def test_brains_are_oriented_like_the_brain(name, normalize):
    # The superior side (the vertices within 30 degrees of +z seen from the centroid) lands within
    # 20 degrees of the north pole, by default (measured 8.4 and 17.1; the Moebius map of least
    # angle energy spreads the area so unevenly that no rotation brought pycortex S1's top nearer
    # than 37) and with --normalize area (13, 5).
    from conformap import sphere_map

    mf = read_mesh(shared_mesh(name))
    m = sphere_map(mf.V, mf.F, quality="fast", normalize=normalize)
    U, w = _centroid_directions(mf.V, mf.F)
    top = U[:, 2] > np.cos(np.radians(30))
    mean = (w[top, None] * m.S[top]).sum(axis=0)
    assert np.degrees(np.arccos(mean[2] / np.linalg.norm(mean))) < 20


def _centroid_directions(V, F):
    from conformap.mesh.geometry import vertex_areas

    w = vertex_areas(V, F)
    d = V - (w @ V) / w.sum()
    return d / np.linalg.norm(d, axis=1, keepdims=True), w


#: What each invalid shared mesh's rejection must point to.
INVALID_WAY_OUT = {
    "bunny_open": "--fill-holes",
    "cow_nonmanifold_vertex": "conformap repair",
    "rocker_arm_genus1": "cut",
}


@pytest.mark.parametrize("name", sorted(SHARED_INVALID))
def test_invalid_mesh_rejection_names_the_way_out(name, capsys):
    assert main(["map", str(shared_mesh(f"invalid/{name}"))]) == 2
    assert INVALID_WAY_OUT[name] in capsys.readouterr().err


def test_bunny_open_maps_to_the_sphere_with_fill_holes(tmp_path, capsys):
    path = shared_mesh("invalid/bunny_open")
    out = tmp_path / "bunny_sphere.obj"
    assert main(["map", str(path), "-o", str(out), "--fill-holes", "--json", "-q"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["distortion"]["flipped"] == 0 and rep["distortion"]["degree"] == pytest.approx(1.0, abs=1e-9)
    mf, res = read_mesh(path), read_mesh(out)
    vmap = np.loadtxt(tmp_path / "bunny_sphere.vertex_map.txt", dtype=int)
    used = np.unique(mf.F)
    assert np.array_equal(vmap, used) and len(res.V) == len(used)  # the input's (used) vertices only, in order
    assert np.array_equal(vmap[res.F], mf.F)  # the input's faces, on those vertices
    assert np.abs(np.linalg.norm(res.V, axis=1) - 1).max() < 1e-9
    assert flipped_faces(res.V, res.F).size == 0


def test_bunny_open_maps_to_the_disk_inside_its_largest_hole():
    from conformap import disk_map
    from conformap.maps.disk import tutte_map
    from conformap.mesh.distortion import planar_summary
    from conformap.mesh.prepare import pieces

    mf = read_mesh(shared_mesh("invalid/bunny_open"))
    (piece,) = pieces(mf.V, mf.F, fill=True, keep_loops=1)
    m = disk_map(piece.V, piece.F)
    d = m.distortion()
    assert d["flipped"] == 0 and d["degree"] == pytest.approx(1.0, abs=1e-9) and d["max_radius_error"] < 1e-12
    tutte = planar_summary(piece.V, tutte_map(piece.V, piece.F, m.boundary), piece.F, m.boundary, circle=True)
    assert d["angle_mean"] < tutte["angle_mean"]


def test_cow_maps_after_repair(tmp_path, capsys):
    fixed = tmp_path / "cow.obj"
    assert main(["repair", str(shared_mesh("invalid/cow_nonmanifold_vertex")), "-o", str(fixed), "-q"]) == 0
    assert "split 1 pinched vertices" in capsys.readouterr().out
    assert main(["map", str(fixed), "-o", str(tmp_path / "s.obj"), "--json", "-q"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["distortion"]["flipped"] == 0 and rep["distortion"]["degree"] == pytest.approx(1.0, abs=1e-9)


def test_rocker_arm_handle_is_no_tiny_handle(capsys):
    path = shared_mesh("invalid/rocker_arm_genus1")
    assert main(["map", str(path), "--remove-handles", "-q"]) == 2
    assert "GenusError" in capsys.readouterr().err  # its handle's loop is 62% of its size: a real one


@pytest.mark.parametrize("out", ["sd.surf.gii", "lh.sphere", "sd.stl"])
def test_a_crowded_map_written_in_float32_is_flip_free_in_the_file(out, tmp_path, capsys):
    # the screwdriver's tip crowds triangles far below float32's spacing: rounding folded 203 of them
    if out.endswith(".stl"):
        pytest.importorskip("meshio", reason="STL is written by meshio (the io extra)")
    assert main(["map", str(shared_mesh("screwdriver")), "-o", str(tmp_path / out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    back = read_mesh(tmp_path / out)
    assert np.count_nonzero(orientation(back.V, back.F) <= 0) == 0 == rep["distortion"]["flipped"]
    unit = back.V / np.linalg.norm(back.V, axis=1, keepdims=True)
    assert degree(unit, back.F) == pytest.approx(1.0, abs=1e-6)
    assert any("float32 rounding folds" in n for n in rep["notes"])
    assert rep["stored"]["folded_by_rounding"] > 100 and 0 < rep["stored"]["turned_deg"] < 1  # (the tip: by the pole)
