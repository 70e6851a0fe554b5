"""Textured export: glTF, OBJ + MTL + PNG and PLY round trips, PNG writing, and refusals that leave nothing."""

import json

import numpy as np
import pytest

from _common import DATA, photograph_top_and_middle
from conformap import MeshWriteError, gallery, read_mesh, sphere_map, write_mesh
from conformap.cli import main
from conformap.mesh.projection import gltf_rotation
from conformap.texture import checkerboard, load_image, texture_coordinates
from conformap.texture.export import export_textured, write_png


@pytest.fixture(scope="module")
def spot_uv():
    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, north=int(np.argmax(mf.V[:, 2])), refine_iterations=0)
    return mf, m, texture_coordinates(mf.V, mf.F, m.S)


@pytest.mark.parametrize("suffix", [".glb", ".obj", ".ply"])
def test_export_round_trips_in_trimesh(spot_uv, tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    _, _, t = spot_uv
    img = checkerboard(128)
    files = export_textured(tmp_path / f"spot{suffix}", t, img)
    assert all(f.exists() for f in files)
    np.testing.assert_array_equal(np.loadtxt(tmp_path / "spot.vertex_map.txt", dtype=int), t.vertex_map)
    back = trimesh.load(tmp_path / f"spot{suffix}", force="mesh", process=False)
    assert len(back.vertices) == len(t.V) and len(back.faces) == len(t.F)
    R = gltf_rotation("z") if suffix == ".glb" else np.eye(3)  # (glTF is +Y up: the z-up surface turned)
    np.testing.assert_allclose(back.vertices, t.V @ R.T, atol=1e-6)
    np.testing.assert_allclose(back.visual.uv, t.UV, atol=1e-6)
    if suffix == ".obj":  # (conformap's own writer: every number read back bit for bit, no trimesh needed)
        lines = (tmp_path / "spot.obj").read_text().splitlines()
        uv = np.array([ln.split()[1:] for ln in lines if ln.startswith("vt ")], dtype=float)
        np.testing.assert_array_equal(uv, t.UV)
        assert lines[0] == "mtllib spot.mtl" and "map_Kd spot.png" in (tmp_path / "spot.mtl").read_text()
    if suffix != ".ply":  # PLY carries uv; its image is written beside it
        mat = back.visual.material
        image = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
        assert np.asarray(image.convert("RGB")).shape == img.shape
    else:
        assert (tmp_path / "spot.png").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


@pytest.mark.needs("trimesh", "PIL")
@pytest.mark.parametrize("up", ["y", "z", "x"])
def test_a_gltf_texture_stands_upright_facing_the_viewer(up, tmp_path, capsys):
    # glTF's viewers look from +Z with +Y up: the photograph's top at +Y, its middle at +Z
    V, F = gallery.bumpy_sphere(3)
    turn = {"z": np.eye(3), "y": gltf_rotation("z"), "x": gltf_rotation("x").T @ gltf_rotation("z")}[up]
    src = write_mesh(tmp_path / "b.obj", V @ turn.T, F)  # (the same surface, its top along +up)
    assert main(["texture", str(src), "-o", str(tmp_path / "b.glb"), "--up", up, "--quality", "fast"]) == 0
    assert ("glTF is +Y up" in capsys.readouterr().out) == (up != "y")
    top, middle = photograph_top_and_middle(tmp_path / "b.glb")
    assert top[1] > 0.9 and middle[2] > 0.9


def test_export_refuses_unknown_suffix(spot_uv, tmp_path):
    with pytest.raises(MeshWriteError, match="unknown textured format"):
        export_textured(tmp_path / "spot.stl", spot_uv[2], checkerboard(64))
    assert list(tmp_path.iterdir()) == []


def test_write_png_round_trips_and_is_atomic(tmp_path):
    pytest.importorskip("PIL")
    img = (np.random.default_rng(2).random((9, 13, 3)) * 255).astype(np.uint8)
    out = write_png(tmp_path / "a.png", img)
    np.testing.assert_array_equal(load_image(out), img)
    with pytest.raises(MeshWriteError):
        write_png(tmp_path / "no" / "such" / "b.png", img)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]


def test_a_glb_read_back_retextured_as_gltf_loads_in_trimesh(tmp_path, capsys):
    trimesh = pytest.importorskip("trimesh")
    from conformap.cli import main

    spot = read_mesh(DATA / "spot.obj")
    glb = tmp_path / "a.glb"
    assert main(["texture", str(DATA / "spot.obj"), "-o", str(glb), "--grid", "--quality", "fast", "-q"]) == 0
    capsys.readouterr()
    back = read_mesh(glb)
    assert back.format == "gltf" and np.array_equal(back.F, spot.F)  # seams merged back: the input's mesh
    assert np.abs(back.V - spot.V).max() < 1e-6  # (glTF stores float32)
    assert any("merged into 2930" in n for n in back.notes)
    gltf = tmp_path / "b.gltf"
    assert main(["texture", str(glb), "-o", str(gltf), "--checker", "--quality", "fast", "--json", "-q"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["up"] == "y" and rep["up_reason"].startswith("auto: glTF")
    loaded = trimesh.load(gltf, force="mesh", process=False)
    vmap = np.loadtxt(tmp_path / "b.vertex_map.txt", dtype=int)
    assert len(loaded.vertices) == len(vmap) == rep["output_vertices"] and len(loaded.faces) == len(spot.F)
    assert np.abs(np.asarray(loaded.vertices) - back.V[vmap]).max() < 1e-6
    assert np.array_equal(vmap[np.asarray(loaded.faces)], back.F)  # each face on copies of its own vertices
    uv = np.asarray(loaded.visual.uv)
    assert uv.shape == (len(vmap), 2) and np.isfinite(uv).all()
    assert not list(tmp_path.glob("*.bin"))  # buffers embedded: one file


def test_gltf_scene_meshes_are_merged_or_chosen(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    from conformap import MeshReadError, gallery

    a, fa = gallery.icosphere(1)
    b, fb = gallery.octahedron()
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(a, fa, process=False), node_name="ball", geom_name="ball_mesh")
    scene.add_geometry(trimesh.Trimesh(b, fb, process=False), node_name="diamond", geom_name="diamond_mesh",
                       transform=trimesh.transformations.translation_matrix([5.0, 0, 0]))  # fmt: skip
    path = tmp_path / "scene.glb"
    path.write_bytes(trimesh.exchange.gltf.export_glb(scene))
    both = read_mesh(path)
    assert len(both.V) == len(a) + len(b) and len(both.F) == len(fa) + len(fb)
    one = read_mesh(path, mesh="diamond")
    assert len(one.V) == len(b) and np.abs(one.V - (b + [5.0, 0, 0])).max() < 1e-6
    with pytest.raises(MeshReadError, match="no mesh named 'cube'.*ball"):
        read_mesh(path, mesh="cube")
    with pytest.raises(MeshReadError, match="for glTF scenes"):
        read_mesh(DATA / "spot.obj", mesh="ball")


@pytest.mark.needs("PIL")
def test_keep_attributes_writes_uv_into_a_copy_of_the_users_obj(tmp_path, capsys):
    from conformap import gallery
    from conformap.cli import main

    V, F = gallery.icosphere(2)
    head = ["# my own file", "mtllib mine.mtl", "o ball", "g shell"]
    body = [f"v {x!r} {y!r} {z!r} 0.5 0.5 0.5" for x, y, z in V.tolist()] + ["vn 0 0 1", "vt 0 0", "usemtl red", "s 1"]
    faces = [f"f {a + 1}/1/1 {b + 1}/1/1 {c + 1}/1/1" for a, b, c in F.tolist()]
    src = tmp_path / "mine.obj"
    src.write_text("\n".join(head + body + faces) + "\n")
    out = tmp_path / "copy.obj"
    assert main(["texture", str(src), "-o", str(out), "--keep-attributes", "--grid", "--quality", "fast", "-q"]) == 0
    capsys.readouterr()
    lines = out.read_text().splitlines()
    kept = [ln for ln in lines if not ln.startswith(("vt ", "f ", "mtllib copy", "usemtl conformap", "# mine.obj"))]
    expected = [ln if not ln.startswith(("mtllib", "usemtl")) else f"# {ln}" for ln in head + body if ln != "vt 0 0"]
    assert kept == expected  # every other line, in order (colours, normals, groups, comments)
    back = read_mesh(out)
    assert np.array_equal(back.V, V) and np.array_equal(back.F, F)  # the user's vertices and faces, in order
    corners = [ln.split()[1:] for ln in lines if ln.startswith("f ")]
    assert all(c.split("/")[2] == "1" for row in corners for c in row)  # normal indices as they were
    vt = np.array([ln.split()[1:] for ln in lines if ln.startswith("vt ")], float)
    assert np.isfinite(vt).all() and len(vt) >= len(V)
    assert (tmp_path / "copy.mtl").exists() and (tmp_path / "copy.png").exists()
    assert main(["texture", str(DATA / "spot.obj"), "-o", str(tmp_path / "x.glb"), "--keep-attributes"]) == 2
    assert "--keep-attributes" in capsys.readouterr().err


def test_index_map_names_keep_a_freesurfer_name_whole(tmp_path):
    from conformap.texture.export import write_vertex_map

    assert write_vertex_map(tmp_path / "lh.sphere", np.arange(3)).name == "lh.sphere.vertex_map.txt"
    assert write_vertex_map(tmp_path / "s.obj", np.arange(3)).name == "s.vertex_map.txt"
    assert write_vertex_map(tmp_path / "b.surf.gii", np.arange(3)).name == "b.surf.vertex_map.txt"
