"""Disk and plane maps of open genus-0 surfaces: boundary on the circle, no flips, below Tutte's error."""

import numpy as np
import pytest

from conformap import GenusError, MapOptions, NotClosedError, OptionError, disk_map, gallery
from conformap.cli._steps import step_lines
from conformap.maps.disk import DISK_FAST_STEPS, PlaneSpace, lifted, lscm, tutte_map
from conformap.mesh.distortion import planar_areas, planar_summary
from conformap.mesh.topology import boundary_loops
from conformap.refine.descent import refine_angles

DISKS = {
    "hemisphere": lambda: gallery.hemisphere(3),
    "face": lambda: gallery.face_patch(12),
    "strip": lambda: gallery.strip(8.0, 64, 8),
}


@pytest.mark.parametrize("name", DISKS)
@pytest.mark.parametrize("boundary", ["conformal", "arclength"])
def test_disk_map_is_flip_free_on_the_circle_and_beats_tutte(name, boundary):
    V, F = DISKS[name]()
    m = disk_map(V, F, boundary=boundary)
    d = m.distortion()
    assert m.w.shape == (len(V),) and m.P.shape == V.shape and np.all(m.P[:, 2] == 0)
    assert d["flipped"] == 0 and abs(d["degree"] - 1) < 1e-9
    assert d["max_radius_error"] < 1e-12
    assert np.all(np.abs(m.w) <= 1 + 1e-12)
    loop = boundary_loops(F)[0]
    tutte = planar_summary(V, tutte_map(V, F), F, loop, circle=True)
    assert d["angle_mean"] < tutte["angle_mean"], (d["angle_mean"], tutte["angle_mean"])
    uv = m.uv
    assert uv.min() >= -1e-12 and uv.max() <= 1 + 1e-12


@pytest.mark.parametrize("name", DISKS)
def test_plane_map_is_flip_free_and_as_large_as_the_input(name):
    V, F = DISKS[name]()
    m = disk_map(V, F, target="plane")
    d = m.distortion()
    assert d["flipped"] == 0 and abs(d["degree"] - 1) < 1e-9 and "max_radius_error" not in d
    area_in = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    assert abs(0.5 * planar_areas(m.w, F).sum() / area_in - 1) < 1e-9
    # a free boundary needs no straightening of corners: at most the disk's error
    assert d["angle_mean"] <= disk_map(V, F).distortion()["angle_mean"] * 1.05


def test_a_flat_disk_maps_to_a_similar_copy_of_itself():
    V, F = gallery.disk_patch(6)
    m = disk_map(V, F, target="plane", refine_iterations=0)
    assert m.distortion()["angle_max"] < 1e-8
    z = V[:, 0] + 1j * V[:, 1]
    w = lscm(V, F, boundary_loops(F)[0])
    s = (w[1] - w[0]) / (z[1] - z[0])
    assert np.abs(w - w[0] - s * (z - z[0])).max() < 1e-9 * abs(s)


def test_the_map_keeps_the_faces_orientation():
    V, F = gallery.face_patch(8)
    for faces in (F, F[:, ::-1]):
        m = disk_map(V, faces, quality="fast")
        assert (planar_areas(m.w, faces) > 0).all()


def test_refinement_in_the_disk_keeps_the_boundary_on_the_circle():
    V, F = gallery.hemisphere(2)
    loop = boundary_loops(F)[0]
    P0 = lifted(tutte_map(V, F, loop))
    P, info = refine_angles(V, F, P0, iterations=15, space=PlaneSpace(loop, "circle"))
    assert info.energy_end < info.energy_start
    assert np.abs(np.linalg.norm(P[loop, :2], axis=1) - 1).max() < 1e-12 and np.all(P[:, 2] == 1)
    assert (planar_areas(P[:, 0] + 1j * P[:, 1], F) > 0).all()
    fixed, _ = refine_angles(V, F, P0, iterations=5, space=PlaneSpace(loop, "fixed"))
    assert np.array_equal(fixed[loop], P0[loop])


def test_surfaces_that_are_not_disks_are_told_what_would_help():
    V, F = gallery.holed_sphere(2, holes=2)
    with pytest.raises(NotClosedError, match="exactly one boundary loop.*--fill-holes"):
        disk_map(V, F)
    with pytest.raises(OptionError, match="closed"):
        disk_map(*gallery.icosphere(1))
    V, F = gallery.torus()
    with pytest.raises(GenusError, match="disk needs genus 0"):
        disk_map(V, F[1:])  # a torus with one triangle removed: one loop, genus 1
    with pytest.raises(OptionError):
        disk_map(*gallery.face_patch(4), target="sphere")
    with pytest.raises(OptionError):
        disk_map(*gallery.face_patch(4), boundary="free")


def test_a_sphere_map_of_an_open_surface_names_the_disk_and_the_holes():
    from conformap import sphere_map

    with pytest.raises(NotClosedError, match="--target disk"):
        sphere_map(*gallery.face_patch(4))
    with pytest.raises(NotClosedError, match="--fill-holes"):
        sphere_map(*gallery.holed_sphere(2, holes=3))


@pytest.mark.needs("PIL")
def test_texture_of_a_disk_comes_straight_from_the_map(tmp_path, capsys):
    import json

    from conformap import write_mesh
    from conformap.cli import main

    V, F = gallery.face_patch(8)
    src = tmp_path / "face.obj"
    write_mesh(src, V, F)
    out = tmp_path / "face_tex.obj"
    assert main(["texture", str(src), "-o", str(out), "--checker", "--json", "-q"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["target"] == "disk" and rep["output_vertices"] == len(V) and rep["seam_faces"] == 0
    vmap = np.loadtxt(tmp_path / "face_tex.vertex_map.txt", dtype=int)
    assert np.array_equal(vmap, np.arange(len(V)))  # no seam: no vertex split
    vt = np.array([ln.split()[1:3] for ln in out.read_text().splitlines() if ln.startswith("vt ")], float)
    m = disk_map(V, F)
    assert len(vt) == len(V) and np.abs(vt - m.uv).max() < 1e-6
    # a sphere's options do not apply to a disk
    assert main(["texture", str(src), "-o", str(out), "--north", "3"]) == 2
    assert "applies to sphere maps only" in capsys.readouterr().err


@pytest.mark.parametrize("target", ["disk", "plane"])
def test_a_disk_map_in_the_spatial_layout_is_the_same_map(monkeypatch, target):
    # (the layout large, badly numbered meshes get, forced: faces reordered, vertices renumbered;
    # the map and its report are the input's)
    import conformap.mesh.ordering as ordering

    V, F = gallery.hemisphere(3)
    start, plain = disk_map(V, F, target=target, refine_iterations=0), disk_map(V, F, target=target)
    monkeypatch.setattr(ordering, "LAYOUT_MIN_FACES", 0)
    monkeypatch.setattr(ordering, "LAYOUT_SHARE", 1.01)
    assert ordering.spatial_face_order(V, F) is not None
    laid_start, laid = disk_map(V, F, target=target, refine_iterations=0), disk_map(V, F, target=target)
    assert np.array_equal(laid.F, F) and step_lines(laid_start.to_dict()["steps"]) == step_lines(
        start.to_dict()["steps"]
    )
    np.testing.assert_allclose(laid_start.w, start.w, atol=1e-9)  # (the start: the same solve)
    # The refinement's stopping rule can flip on rounding (another backend, the faces' order), and
    # this small disk's figures with it (2.821 / 2.808 degrees here, 2.835 / 2.794 with SuperLU, 0.12
    # apart with the oldest dependencies): only the properties and the quality are held.
    a, b = plain.distortion(), laid.distortion()
    assert b["flipped"] == 0 and b["degree"] == pytest.approx(1.0, abs=1e-9)
    assert abs(b["angle_mean"] - a["angle_mean"]) < 0.1 * a["angle_mean"]
    if target == "disk":
        assert b["max_radius_error"] < 1e-9


def test_fast_disk_maps_keep_their_own_budget():
    # the sphere map's fast takes 4 steps and polishes its worst corners; the disk map, without a
    # polish, keeps 9 (DISK_FAST_STEPS), unless told otherwise
    V, F = gallery.hemisphere(4)
    steps = [s.iterations for s in disk_map(V, F, quality="fast").steps if s.iterations]
    assert steps == [DISK_FAST_STEPS] and DISK_FAST_STEPS > MapOptions(quality="fast").refine_iterations
    assert [s.iterations for s in disk_map(V, F, quality="fast", refine_iterations=3).steps if s.iterations] == [3]
    assert disk_map(V, F, quality="fast").quality == "fast"
