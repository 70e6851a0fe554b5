"""Textured export: glTF, OBJ + MTL + PNG and PLY round trips, PNG writing, and refusals that leave nothing."""

import numpy as np
import pytest

from _common import DATA
from conformap import MeshWriteError, read_mesh, sphere_map
from conformap.export import export_textured, write_png
from conformap.texture import checkerboard, load_image, texture_coordinates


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
    np.testing.assert_allclose(back.vertices, t.V, atol=1e-6)
    np.testing.assert_allclose(back.visual.uv, t.UV, atol=1e-6)
    if suffix != ".ply":  # PLY carries uv; its image is written beside it
        mat = back.visual.material
        image = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
        assert np.asarray(image.convert("RGB")).shape == img.shape
    else:
        assert (tmp_path / "spot.png").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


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
