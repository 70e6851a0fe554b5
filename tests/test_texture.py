"""Texture coordinates, seams, poles, affine changes and built-in images (exports: test_export.py)."""

import numpy as np
import pytest

from _common import DATA
from conformap import ImageReadError, gallery, read_mesh, sphere_map
from conformap.texture import (
    affine_uv,
    checkerboard,
    grid_texture,
    load_image,
    photo_texture,
    sample_texture,
    spherical_uv,
    texture_coordinates,
)
from conformap.texture.export import write_png


@pytest.fixture(scope="module")
def spot_uv():
    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, north=int(np.argmax(mf.V[:, 2])))
    return mf, m, texture_coordinates(mf.V, mf.F, m.S)


def test_uv_ranges_and_meaning():
    UV = spherical_uv(np.array([[0, 0, 1.0], [0, 0, -1.0], [-1.0, 0, 0], [0, -1.0, 0]]))
    np.testing.assert_allclose(UV[:, 1], [1, 0, 0.5, 0.5])
    np.testing.assert_allclose(UV[2:, 0], [0.5, 0.75])
    V, F = gallery.icosphere(3)
    UV = spherical_uv(V)
    assert UV.min() >= 0 and UV[:, 0].max() < 1 and UV[:, 1].max() <= 1


@pytest.mark.parametrize("north", [None, 0])
def test_seam_splitting_bounds_u_span_and_keeps_vertex_data(north):
    V, F = gallery.bumpy_sphere(4)
    m = sphere_map(V, F, north=north)
    raw = spherical_uv(m.S)[F, 0]
    assert (raw.max(1) - raw.min(1)).max() > 0.9  # without splitting some triangle wraps the image
    t = texture_coordinates(V, F, m.S)
    assert t.u_span().max() <= 0.5
    assert t.seam_faces > 0
    np.testing.assert_array_equal(t.vertex_map[: len(V)], np.arange(len(V)))
    np.testing.assert_array_equal(t.V, V[t.vertex_map])
    np.testing.assert_array_equal(t.vertex_map[t.F], F)  # same triangles, in the same order
    # copies share the v of their vertex and u differs by a whole turn (or is a pole copy)
    v = spherical_uv(m.S)[t.vertex_map]
    np.testing.assert_allclose(t.UV[:, 1], v[:, 1], atol=1e-12)
    if north is None:
        assert t.pole_inside == 2 and t.pole_faces == 0  # both poles fall inside triangles
    else:
        assert t.pole_inside == 0 and t.pole_faces > 0


def test_pole_fans_take_the_opposite_edges_u(spot_uv):
    mf, m, t = spot_uv
    pole = int(np.argmax(mf.V[:, 2]))
    fan = np.flatnonzero(np.any(mf.F == pole, axis=1))
    assert t.pole_faces >= len(fan)
    for f in fan:
        k = int(np.flatnonzero(mf.F[f] == pole)[0])
        others = [t.F[f, j] for j in range(3) if j != k]
        assert t.UV[t.F[f, k], 0] == pytest.approx(t.UV[others, 0].mean(), abs=1e-12)
        assert t.UV[t.F[f, k], 1] == pytest.approx(1.0)


def test_affine_change_of_texture():
    UV = np.random.default_rng(0).random((50, 2))
    np.testing.assert_allclose(affine_uv(UV), UV)
    np.testing.assert_allclose(affine_uv(affine_uv(UV, rotate=30), rotate=-30), UV, atol=1e-12)
    S = affine_uv(UV, scale=(2, 3), shift=(0.1, -0.2))
    np.testing.assert_allclose(S, (UV - 0.5) * [2, 3] + 0.5 + [0.1, -0.2])
    d = np.linalg.norm(affine_uv(UV, rotate=77)[:, None] - affine_uv(UV, rotate=77)[None], axis=2)
    np.testing.assert_allclose(d, np.linalg.norm(UV[:, None] - UV[None], axis=2), atol=1e-12)  # rotations keep lengths


@pytest.mark.needs("matplotlib", "PIL")
def test_builtin_images():
    c, g, p = checkerboard(256, (8, 4)), grid_texture(512), photo_texture()
    assert c.shape == (128, 256, 3) and c.dtype == np.uint8 and len(np.unique(c.reshape(-1, 3), axis=0)) == 2
    assert g.shape == (256, 512, 3) and (g == 255).all(axis=2).mean() > 0.8
    assert g[128, 300].tolist() == [200, 30, 30]  # the equator is red
    assert p.ndim == 3 and min(p.shape[:2]) > 200 and p.std() > 20  # a real photograph, not blank
    np.testing.assert_array_equal(sample_texture(c, np.array([[0.01, 0.99]])), c[:1, :1].reshape(1, 3))


@pytest.mark.needs("PIL")
def test_load_image_round_trip_and_errors(tmp_path):
    img = (np.random.default_rng(1).random((20, 30, 3)) * 255).astype(np.uint8)
    write_png(tmp_path / "a.png", img)
    np.testing.assert_array_equal(load_image(tmp_path / "a.png"), img)
    with pytest.raises(ImageReadError, match="no such file"):
        load_image(tmp_path / "missing.png")
    (tmp_path / "bad.png").write_text("not an image")
    with pytest.raises(ImageReadError, match="not a readable image"):
        load_image(tmp_path / "bad.png")
