"""Repair: each defect fixed and counted, the rest untouched, every output vertex traced to its input."""

import json

import numpy as np
import pytest

from _common import DATA
from conformap import NotTriangleMeshError, gallery, read_mesh, sphere_map, validate, write_mesh
from conformap.cli import main
from conformap.mesh.repair import repair_mesh


def _soup(V, F):
    """Every face with its own three vertices, as an STL file has them."""
    return V[F.ravel()], np.arange(3 * len(F)).reshape(-1, 3)


def test_a_valid_mesh_is_left_as_it_is():
    V, F = gallery.icosphere(2)
    W, G, vmap, rep = repair_mesh(V, F)
    assert rep.lines() == [] and not rep.changed
    assert np.array_equal(W, V) and np.array_equal(G, F) and np.array_equal(vmap, np.arange(len(V)))


def test_a_triangle_soup_is_welded_back_in_first_come_order():
    V, F = gallery.icosphere(2)
    S, T = _soup(V, F)
    W, G, vmap, rep = repair_mesh(S, T)
    assert rep.merged_vertices == len(S) - len(V) and validate(W, G).valid
    assert np.array_equal(W, S[vmap]) and np.all(np.diff(vmap) > 0)  # input order kept
    assert sphere_map(W, G, quality="fast").distortion()["flipped"] == 0


def test_near_duplicates_merge_within_the_tolerance_only():
    V, F = gallery.icosphere(1)
    V2 = np.concatenate([V, V[F[-1]] + 1e-12])
    F2 = np.concatenate([F[:-1], [[42, 43, 44]]])
    assert validate(*repair_mesh(V2, F2)[:2]).valid
    W, G, _, rep = repair_mesh(V2, F2, tolerance=1e-14)
    assert rep.merged_vertices == 0 and not validate(W, G).valid
    W, G, _, rep = repair_mesh(V2 * 1e200, F2)  # relative to the mesh's size, at any scale
    assert rep.merged_vertices == 3 and validate(W, G).valid


def test_degenerate_duplicate_and_stray_elements_are_dropped_and_counted():
    V, F = gallery.icosphere(1)
    V2 = np.concatenate([V, [[np.nan, 0, 0], [5.0, 5, 5]]])  # a NaN vertex and a stray one
    F2 = np.concatenate([F, [[0, 0, 1]], F[:2, ::-1], [[0, 1, 42]], [[0, 1, 99]]])
    W, G, vmap, rep = repair_mesh(V2, F2)
    assert rep.repeated_index_faces == 1 and rep.duplicate_faces == 2
    assert rep.nonfinite_faces == 1 and rep.out_of_range_faces == 1 and rep.unreferenced_vertices == 2
    assert validate(W, G).valid and np.array_equal(vmap, np.arange(len(V)))
    assert len(rep.lines()) == 5


def test_zero_area_faces_are_dropped():
    V, F = gallery.icosphere(1)
    V2 = np.concatenate([V, [(V[0] + V[1]) / 2]])  # a point on an edge: a flat triangle on it
    W, G, _, rep = repair_mesh(V2, np.concatenate([F, [[0, 1, 42]]]))
    assert rep.zero_area_faces == 1 and rep.unreferenced_vertices == 1 and len(G) == len(F)


def test_orientation_is_made_consistent_keeping_the_majority():
    V, F = gallery.icosphere(2)
    bad = np.random.default_rng(0).random(len(F)) < 0.3
    F2 = np.where(bad[:, None], F[:, ::-1], F)
    W, G, _, rep = repair_mesh(V, F2)
    assert rep.reoriented_faces == bad.sum() and validate(W, G).valid and not validate(W, G).inward
    assert np.array_equal(_rotated_to_min(G), _rotated_to_min(F))  # the same faces, the same way round


def _rotated_to_min(F):
    k = np.argmin(F, axis=1)
    return np.stack([F[np.arange(len(F)), (k + j) % 3] for j in range(3)], axis=1)


def test_a_pinched_vertex_is_split_and_a_fin_detached():
    V, F = gallery.icosphere(1)
    # a second sphere touching the first at one vertex: a pinch
    k = len(V)
    top, bottom = int(np.argmax(V[:, 2])), int(np.argmin(V[:, 2]))
    V2 = np.concatenate([V, V + V[top] - V[bottom]])
    F2 = np.concatenate([F, F + k])
    F2[F2 == bottom + k] = top
    W, G, vmap, rep = repair_mesh(V2, F2)
    assert rep.split_vertices == 1 and rep.vertex_copies == 1 and vmap[-1] == top
    assert rep.unreferenced_vertices == 1  # the second sphere's own bottom, welded into the pinch
    W, G, _, rep = repair_mesh(V2, F2, largest_only=True)
    assert rep.removed_pieces == 1 and validate(W, G).valid
    # a fin: a third face on an existing edge
    a, b = F[0, 0], F[0, 1]
    V3 = np.concatenate([V, [V[a] + V[b] + 0.5]])
    W, G, _, rep = repair_mesh(V3, np.concatenate([F, [[a, b, k]]]))
    assert rep.nonmanifold_edge_faces == 1 and validate(W, G).valid


def test_at_a_fin_the_surface_is_kept_and_the_fin_dropped():
    V, F = gallery.icosphere(2)
    a, b = F[0, 0], F[0, 1]
    V2 = np.concatenate([V, [V[a] + V[b]]])
    for faces in ([[a, b, len(V)]], F), (F, [[a, b, len(V)]]):  # the fin first, then last
        W, G, vmap, rep = repair_mesh(V2, np.concatenate(faces))
        assert rep.nonmanifold_edge_faces == 1 and rep.opened_edges == 0 and validate(W, G).valid
        assert np.array_equal(vmap, np.arange(len(V)))


def test_a_repair_that_opens_holes_counts_their_edges():
    V, F = gallery.icosphere(2)
    V = V.copy()
    V[F[5, 2]] = (V[F[5, 0]] + V[F[5, 1]]) / 2  # face 5 now has zero area: dropped
    F2 = np.concatenate([F, [[0, 1, 999]]])  # out of range: dropped, and the sphere's edges stay closed
    _, _, _, rep = repair_mesh(V, F2)
    assert rep.zero_area_faces == 1 and rep.out_of_range_faces == 1 and rep.opened_edges == 3
    far = int(np.argmin(V @ V[F[5, 0]]))  # (its hole apart from face 5's)
    V[far] = np.nan  # its faces dropped: a hole of as many more edges
    k = int(np.count_nonzero((F == far).any(axis=1)))
    _, _, _, rep = repair_mesh(V, F)
    assert rep.nonfinite_faces == k and rep.opened_edges == 3 + k


@pytest.mark.needs("meshio")
def test_map_repair_that_opens_a_hole_says_so_and_fill_holes_closes_it(tmp_path, capsys):
    V, F = gallery.icosphere(2)
    V = V.copy()
    V[100] = np.nan  # a damaged vertex: the repair drops its faces
    src = tmp_path / "nan.obj"  # (written by hand: write_mesh refuses NaN)
    src.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V) + "".join(f"f {a} {b} {c}\n" for a, b, c in F + 1))
    out = tmp_path / "s.obj"
    assert main(["map", str(src), "--repair", "-q", "-o", str(out)]) == 2  # (was mapped onto a disk)
    err = capsys.readouterr().err.strip()
    k = int(np.count_nonzero((F == 100).any(axis=1)))
    assert f"opened {k} boundary edges" in err and "--fill-holes" in err and not out.exists()
    assert main(["map", str(src), "--repair", "--fill-holes", "-q", "-o", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["target"] == "sphere" and rep["distortion"]["flipped"] == 0


@pytest.mark.needs("meshio")
def test_repair_command_writes_the_mesh_and_the_index_map(tmp_path, capsys):
    V, F = _soup(*gallery.icosphere(2))
    src = tmp_path / "soup.ply"
    write_mesh(src, V, F)
    out = tmp_path / "fixed.obj"
    assert main(["repair", str(src), "-o", str(out), "--tolerance", "0", "-q"]) == 0
    text = capsys.readouterr().out
    assert "changed:           merged" in text and "now:               a closed genus-0 surface" in text
    res = read_mesh(out)
    vmap = np.loadtxt(tmp_path / "fixed.vertex_map.txt", dtype=int)
    assert len(vmap) == len(res.V) == 162 and np.allclose(res.V, V[vmap])
    assert main(["repair", str(src), "-o", str(out), "--tolerance", "-1"]) == 2
    assert "--tolerance" in capsys.readouterr().err


@pytest.mark.needs("meshio")
def test_map_repair_then_maps(tmp_path, capsys):
    V, F = _soup(*gallery.icosphere(2))
    src = tmp_path / "soup.ply"
    write_mesh(src, V, F)
    out = tmp_path / "s.obj"
    assert main(["map", str(src), "-o", str(out), "--repair", "--quality", "fast", "--json", "-q"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["distortion"]["flipped"] == 0 and any(n.startswith("repair: merged") for n in rep["notes"])
    vmap = np.loadtxt(tmp_path / "s.vertex_map.txt", dtype=int)
    assert len(read_mesh(out).V) == len(vmap) == 162


def test_spot_holes_is_told_it_is_still_open(tmp_path, capsys):
    assert main(["repair", str(DATA / "spot_holes.obj"), "-o", str(tmp_path / "r.obj"), "-q"]) == 0
    out = capsys.readouterr().out
    assert "changed:           nothing" in out and "still:" in out and "--fill-holes" in out


def test_repair_of_nothing_usable_is_empty_or_a_documented_error():
    W, G, vmap, rep = repair_mesh(np.full((3, 3), np.nan), [[0, 1, 2]])
    assert len(G) == 0 and len(W) == 0 and len(vmap) == 0 and rep.nonfinite_faces == 1
    for V, F in ((np.zeros((0, 3)), np.zeros((0, 3), int)), (np.eye(3), [[0, 1, 2, 0]]), (np.eye(3), [[0.5, 1, 2]])):
        with pytest.raises(NotTriangleMeshError):
            repair_mesh(V, F)


def test_pieces_of_arrays_with_bad_indices_is_a_documented_error():
    from conformap import FaceIndexError
    from conformap.mesh.prepare import pieces

    V, F = gallery.icosphere(1)
    for bad in (-1, 10**12):
        F2 = F.copy()
        F2[3, 1] = bad
        with pytest.raises(FaceIndexError):
            pieces(V, F2, fill=True)
        with pytest.raises(FaceIndexError):
            pieces(V, F2, component="largest")


def test_a_repair_that_leaves_nothing_is_an_error_and_writes_nothing(tmp_path, capsys):
    src = tmp_path / "idx.obj"
    src.write_text("v 0 0 0\nf 1 2 3\n")  # one face, on vertices that do not exist
    for argv in (["repair", str(src), "-o", str(tmp_path / "r.obj")], ["map", str(src), "-o", str(tmp_path / "m.obj"),
                                                                       "--repair"]):  # fmt: skip
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "the repair left no face: dropped 1 faces with vertex indices out of range" in err
        assert err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["idx.obj"]
