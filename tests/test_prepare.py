"""Holes, pieces and stray vertices, handled only when asked, with the input's vertices traceable."""

import json

import numpy as np
import pytest

from _common import DATA
from conformap import NonManifoldVertexError, OptionError, gallery, read_mesh, sphere_map, validate
from conformap.cli import main
from conformap.mesh.prepare import boundary_loop_count, fill_holes, pieces


def test_fill_holes_closes_every_loop_after_the_input_vertices():
    V, F = gallery.holed_sphere(3, holes=4)
    V2, F2, holes = fill_holes(V, F)
    assert len(holes) == 4 and len(V2) == len(V) + 4 and np.array_equal(V2[: len(V)], V)
    assert np.array_equal(F2[: len(F)], F)
    assert validate(V2, F2).valid
    m = sphere_map(V2, F2, quality="fast")
    assert m.distortion()["flipped"] == 0


def test_fill_holes_limits_and_keeps():
    mf = read_mesh(DATA / "spot_holes.obj")
    V, F = mf.V, mf.F
    assert boundary_loop_count(F) == 3
    _, F2, holes = fill_holes(V, F, max_edges=14)
    assert sorted(h.edges for h in holes) == [10, 14] and boundary_loop_count(F2) == 1
    _, F3, holes = fill_holes(V, F, keep=1)
    assert [h.edges for h in holes] == [14, 10] and boundary_loop_count(F3) == 1


def test_fill_holes_refuses_a_pinched_boundary():
    V, F = gallery.disk_patch(3)
    right, left = int(np.argmax(V[:, 0])), int(np.argmin(V[:, 0]))
    # a second disk beside the first, its leftmost vertex the first's rightmost: a bow tie
    others = np.flatnonzero(np.arange(len(V)) != left)
    remap = np.empty(len(V), np.int64)
    remap[others] = len(V) + np.arange(len(others))
    remap[left] = right
    V2 = np.concatenate([V, V[others] + [2.0, 0, 0]])
    with pytest.raises(NonManifoldVertexError, match="boundary more than once"):
        fill_holes(V2, np.concatenate([F, remap[F]]))


def test_pieces_orders_by_size_and_says_what_was_left_out():
    a, fa = gallery.icosphere(2)
    b, fb = gallery.icosphere(1)
    V = np.concatenate([b + 3, [[9.0, 9, 9]], a])  # small piece first, a stray vertex, then the large one
    F = np.concatenate([fb, fa + len(b) + 1])
    largest = pieces(V, F, component="largest")
    assert len(largest) == 1 and len(largest[0].vertices) == len(a)
    assert np.array_equal(largest[0].V, V[largest[0].vertices])
    assert any("1 of 2 components" in n for n in largest[0].notes)
    assert any("belong to no face" in n and "42" in n for n in largest[0].notes)
    both = pieces(V, F, component="all")
    assert [len(p.vertices) for p in both] == [len(a), len(b)] and [p.number for p in both] == [0, 1]
    assert pieces(V, F, component=1)[0].vertices.tolist() == list(range(len(b)))
    whole = pieces(V, F)
    assert len(whole) == 1 and whole[0].is_whole(len(V))
    for bad in (2, "biggest", 1.5, True):
        with pytest.raises(OptionError):
            pieces(V, F, component=bad)


def _obj(path, V, F):
    from conformap import write_mesh

    write_mesh(path, V, F)
    return str(path)


def test_map_fill_holes_writes_the_input_vertices_only(tmp_path, capsys):
    src = DATA / "spot_holes.obj"
    out = tmp_path / "s.obj"
    assert main(["map", str(src), "-o", str(out), "--fill-holes", "--json", "-q"]) == 0
    rep = json.loads(capsys.readouterr().out)
    mf, res = read_mesh(src), read_mesh(out)
    assert res.V.shape == mf.V.shape and np.array_equal(res.F, mf.F)
    assert np.abs(np.linalg.norm(res.V, axis=1) - 1).max() < 1e-9
    assert rep["distortion"]["flipped"] == 0 and abs(rep["distortion"]["degree"] - 1) < 1e-9
    assert any("closed 3 holes" in n for n in rep["notes"])
    vmap = np.loadtxt(tmp_path / "s.vertex_map.txt", dtype=int)
    assert np.array_equal(vmap, np.arange(len(mf.V)))


def test_map_picks_the_disk_for_one_loop_and_says_so(tmp_path, capsys):
    V, F = gallery.face_patch(8)
    src = _obj(tmp_path / "face.obj", V, F)
    out = tmp_path / "disk.obj"
    assert main(["map", src, "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "target:            the unit disk" in text and "wrote:" in text
    res = read_mesh(out)
    assert res.V.shape == V.shape and np.all(res.V[:, 2] == 0)
    assert np.abs(np.linalg.norm(res.V[np.abs(res.V).max(axis=1) > 0], axis=1)).max() <= 1 + 1e-9
    assert not (tmp_path / "disk.vertex_map.txt").exists()  # the whole input, in order: no index map


@pytest.mark.needs("meshio")
def test_map_disk_of_the_largest_loop(tmp_path, capsys):
    out = tmp_path / "d.ply"
    assert main(["map", str(DATA / "spot_holes.obj"), "-o", str(out), "--target", "disk", "--fill-holes",
                 "--json", "-q"]) == 0  # fmt: skip
    rep = json.loads(capsys.readouterr().out)
    assert rep["target"] == "disk" and rep["distortion"]["max_radius_error"] < 1e-12
    assert rep["boundary_vertices"] == 27 and rep["distortion"]["flipped"] == 0


def test_map_each_component(tmp_path, capsys):
    V, F = gallery.two_spheres(1)
    src = _obj(tmp_path / "two.obj", V, F)
    assert main(["map", src, "-o", str(tmp_path / "s.obj"), "--component", "all", "--json", "-q"]) == 0
    reps = json.loads(capsys.readouterr().out)
    assert [r["piece"]["label"] for r in reps] == ["component 0 of 2", "component 1 of 2"]
    for k in (0, 1):
        part = read_mesh(tmp_path / f"s.part{k}.obj")
        vmap = np.loadtxt(tmp_path / f"s.part{k}.vertex_map.txt", dtype=int)
        assert len(part.V) == len(vmap) == 42 and np.array_equal(vmap, np.arange(42) + 42 * k)


@pytest.mark.parametrize(
    ("extra", "msg"),
    [
        (["--component", "7"], "component 7 does not exist"),
        (["--component", "many"], "--component must be"),
        (["--fill-holes", "2"], "at least 3"),
        (["--target", "disk", "--north", "3"], "--north applies to sphere maps only"),
    ],
)
def test_surface_option_mistakes_are_one_line(extra, msg, tmp_path, capsys):
    V, F = gallery.two_spheres(1) if "--component" in extra else gallery.face_patch(4)
    src = _obj(tmp_path / "m.obj", V, F)
    assert main(["map", src, *extra]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_rejections_name_the_options_that_help(tmp_path, capsys):
    V, F = gallery.two_spheres(1)
    assert main(["map", _obj(tmp_path / "two.obj", V, F)]) == 2
    assert "--component largest" in capsys.readouterr().err
    V, F = gallery.holed_sphere(2, holes=3)
    assert main(["map", _obj(tmp_path / "holes.obj", V, F)]) == 2
    assert "--fill-holes" in capsys.readouterr().err


def test_remove_handles_cuts_a_tiny_handle_only():
    from conformap.mesh.prepare import remove_handles, shortest_handle_loop

    V, F = gallery.sphere_with_handle()
    assert validate(V, F).genus == 1
    length, cycle = shortest_handle_loop(V, F)
    assert len(cycle) == 6 and length / np.linalg.norm(np.ptp(V, axis=0)) < 0.05
    V2, F2, extra, handles = remove_handles(V, F)
    assert len(handles) == 1 and validate(V2, F2).valid
    assert np.array_equal(V2[: len(V)], V) and len(extra) == len(V2) - len(V)
    copies = extra[extra >= 0]
    assert len(copies) == 6 and np.array_equal(V2[len(V) : len(V) + 6], V[copies])
    assert sphere_map(V2, F2, quality="fast").distortion()["flipped"] == 0
    assert remove_handles(V, F, max_size=0.01)[3] == []  # a smaller limit: left alone
    assert shortest_handle_loop(*gallery.icosphere(2)) is None


def test_map_remove_handles_writes_the_input_faces(tmp_path, capsys):
    V, F = gallery.sphere_with_handle()
    src = _obj(tmp_path / "h.obj", V, F)
    assert main(["map", src, "-q"]) == 2
    assert "--remove-handles" in capsys.readouterr().err
    out = tmp_path / "s.obj"
    assert main(["map", src, "-o", str(out), "--remove-handles", "--json", "-q"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert any(n.startswith("cut 1 tiny handles") for n in rep["notes"]) and rep["distortion"]["flipped"] == 0
    res = read_mesh(out)
    assert res.V.shape == V.shape and np.array_equal(res.F, F)
    assert main(["map", src, "--remove-handles", "0"]) == 2 and "positive" in capsys.readouterr().err


def test_a_handle_too_long_to_cut_is_said_with_the_size_that_would_cut_it(tmp_path, capsys):
    V, F = gallery.sphere_with_handle()
    src = _obj(tmp_path / "h.obj", V, F)
    assert main(["map", src, "-q", "--remove-handles", "0.001"]) == 2
    err = capsys.readouterr().err.strip()
    assert "GenusError" in err and "cut 0 handles" in err and len(err.splitlines()) == 1
    size = err.split("--remove-handles ")[-1].split()[0]  # the size it names
    assert 0.001 < float(size) < 0.05
    assert main(["map", src, "-q", "--remove-handles", size, "-o", str(tmp_path / "s.obj")]) == 0


def test_repair_remove_handles_marks_new_vertices(tmp_path, capsys):
    V, F = gallery.sphere_with_handle()
    src = _obj(tmp_path / "h.obj", V, F)
    out = tmp_path / "r.obj"
    assert main(["repair", src, "-o", str(out), "--remove-handles", "-q"]) == 0
    assert "now:               a closed genus-0 surface" in capsys.readouterr().out
    res = read_mesh(out)
    vmap = np.loadtxt(tmp_path / "r.vertex_map.txt", dtype=int)
    assert len(vmap) == len(res.V) and validate(res.V, res.F).valid
    known = vmap >= 0
    assert np.allclose(res.V[known], V[vmap[known]]) and (~known).sum() == 2  # the two caps' centres


def test_check_accepts_a_disk_and_says_so(tmp_path, capsys):
    src = _obj(tmp_path / "face.obj", *gallery.face_patch(4))
    assert main(["check", src]) == 0
    assert "maps to the disk" in capsys.readouterr().out
    assert main(["check", src, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["target"] == "disk"
    assert main(["check", str(DATA / "spot_holes.obj")]) == 1


def test_boundary_loop_count_of_closed_meshes_by_paired_edges():
    # the O(m) test of paired directed edges (no sort) says 0 for closed consistent meshes at once;
    # any face taken away, a face turned over, a non-manifold edge: the exact count decides, as before
    from conformap.mesh.prepare import _reverses_paired, boundary_loop_count
    from conformap.mesh.topology import boundary_loop_sizes

    V, F = gallery.icosphere(1)
    assert _reverses_paired(F, len(V)) and boundary_loop_count(F) == 0
    for f in range(len(F)):  # (every single hole is seen)
        G = np.delete(F, f, axis=0)
        assert not _reverses_paired(G, len(V)) and boundary_loop_count(G) == 1
    turned = F.copy()
    turned[3] = turned[3, [0, 2, 1]]
    assert not _reverses_paired(turned, len(V)) and boundary_loop_count(turned) == len(boundary_loop_sizes(turned)) == 0
    fin = np.vstack([F, [[F[0, 0], F[0, 1], len(V)]]])  # (a third face on an edge, its other edges open)
    assert not _reverses_paired(fin, len(V) + 1) and boundary_loop_count(fin) == 1
    Vh, Fh = gallery.holed_sphere(2, holes=3)
    assert boundary_loop_count(Fh) == 3 and boundary_loop_count(gallery.bumpy_sphere(2)[1]) == 0
    assert boundary_loop_count(np.zeros((0, 3), np.int64)) == 0
