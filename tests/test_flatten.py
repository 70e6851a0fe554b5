"""Flat maps: the projections' own properties, the flat mesh's vertex order, the raster, and ``conformap flatten``."""

import json

import numpy as np
import pytest

from _common import DATA
from conformap import gallery, read_mesh
from conformap.cli import main
from conformap.mesh.distortion import corner_angles, solid_angles
from conformap.mesh.geometry import face_areas
from conformap.texture.flatten import PROJECTIONS, flat_mesh, flat_raster, pole_rotation, project, unproject


def _points(k=2000, seed=0):
    P = np.random.default_rng(seed).normal(size=(k, 3))
    return P / np.linalg.norm(P, axis=1, keepdims=True)


@pytest.mark.parametrize("projection", PROJECTIONS)
def test_projections_invert(projection):
    S = _points()
    np.testing.assert_allclose(unproject(project(S, projection), projection), S, atol=1e-12)


def test_outside_the_frame_is_nan():
    assert np.isnan(unproject(np.array([[200.0, 0.0]]), "latlong")).all()
    assert np.isnan(unproject(np.array([[2.9, 0.0]]), "mollweide")).all()
    assert not np.isnan(unproject(np.array([[0.0, 0.0]]), "mollweide")).any()


def test_mollweide_keeps_area_shares_and_stereographic_keeps_angles():
    S, F = gallery.icosphere(5)
    share = solid_angles(S, F) / (4 * np.pi)
    m = flat_mesh(S, F, S, "mollweide")
    flat = face_areas(m.V, m.F) / face_areas(m.V, m.F).sum()
    assert np.abs(flat - share).sum() < 0.02  # chords against curved triangles, and the seam's slivers
    s = flat_mesh(S, F, S, "stereographic")
    north = S[F[s.faces]].mean(axis=1)[:, 2] > 0  # the plane inside the unit circle
    err = np.degrees(np.abs(corner_angles(s.V, s.F) - corner_angles(S, F[s.faces])))[north]
    assert err.mean() < 1.0  # (chords: the discrete error of icosphere(5), 0.4 degrees)
    latlong = flat_mesh(S, F, S, "latlong")
    err_ll = np.degrees(np.abs(corner_angles(latlong.V, latlong.F) - corner_angles(S, F)))
    assert err_ll.mean() > 5 * err.mean()  # the equirectangular map is neither


@pytest.mark.parametrize("projection", PROJECTIONS)
def test_flat_mesh_keeps_the_input_vertices_first_in_order(projection):
    V, F = gallery.bumpy_sphere(3)
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    m = flat_mesh(V, F, S, projection)
    n = len(V)
    assert np.all(m.V[:, 2] == 0)
    np.testing.assert_array_equal(m.vertex_map[:n], np.arange(n))
    XY = project(S, projection)
    lon, lat = project(S, "latlong").T
    ok = np.all(np.isfinite(XY), axis=1) & (np.abs(lon) < 179.9) & (np.abs(lat) < 89.9)  # off the seam, poles
    np.testing.assert_allclose(m.V[:n][ok, :2], XY[ok], atol=1e-9)
    if projection == "stereographic":
        assert len(m.V) == n and 0 < len(F) - len(m.F) <= 6  # the fan around the projection point
    else:
        assert len(m.F) == len(F)
        A = face_areas(m.V, m.F)
        assert A.max() < 50 * np.median(A)  # no face spans the map across the seam


def test_pole_rotation_puts_the_vertex_north():
    S = _points(50)
    R = pole_rotation(S, 7)
    np.testing.assert_allclose((S @ R.T)[7], [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("projection", PROJECTIONS)
def test_raster_interpolates_a_linear_function(projection):
    S, F = gallery.icosphere(4)
    img, extent = flat_raster(S, F, S[:, 2], projection, width=240)
    h, w = img.shape
    assert extent[1] > extent[0] and abs(w / h - (extent[1] - extent[0]) / (extent[3] - extent[2])) < 0.02
    xs = extent[0] + (np.arange(w) + 0.5) * (extent[1] - extent[0]) / w
    ys = extent[3] - (np.arange(h) + 0.5) * (extent[3] - extent[2]) / h
    X, Y = np.meshgrid(xs, ys)
    P = unproject(np.stack([X.ravel(), Y.ravel()], axis=1), projection)
    inside = np.isfinite(img.ravel())
    np.testing.assert_array_equal(inside, np.all(np.isfinite(P), axis=1))
    assert np.abs(img.ravel()[inside] - P[inside, 2]).max() < 0.01


@pytest.fixture
def spot(tmp_path):
    import shutil

    p = tmp_path / "spot.obj"
    shutil.copy(DATA / "spot.obj", p)
    return p


def test_flatten_writes_the_image_and_the_flat_mesh(spot, tmp_path, capsys):
    pytest.importorskip("pyvista", reason="the flat map's figure needs the render extra")
    from conformap.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    out, mesh = tmp_path / "flat.png", tmp_path / "flat.obj"
    overlay = tmp_path / "x.txt"
    V = read_mesh(spot).V
    np.savetxt(overlay, V[:, 0])
    argv = ["flatten", str(spot), "-o", str(out), "--mesh", str(mesh), "--overlay", str(overlay),
            "--units", "m", "--projection", "mollweide", "--quality", "fast", "--json"]  # fmt: skip
    assert main(argv) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["overlay"] == "x.txt (m)" and rep["projection"] == "mollweide"
    assert rep["distortion"]["flipped"] == 0
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[1] > 2 * img.shape[0]  # three panels side by side
    assert np.mean(np.any(img < 245, axis=2)) > 0.1
    flat = read_mesh(mesh)
    assert np.all(flat.V[:, 2] == 0)
    vmap = np.loadtxt(tmp_path / "flat.vertex_map.txt", dtype=int)
    assert len(vmap) == len(flat.V) and np.array_equal(vmap[: len(V)], np.arange(len(V)))


def test_flatten_bad_overlay_or_pole_is_one_line_and_writes_nothing(spot, tmp_path, capsys):
    out = tmp_path / "flat.png"
    bad = tmp_path / "short.txt"
    np.savetxt(bad, np.zeros(10))
    assert main(["flatten", str(spot), "-o", str(out), "--overlay", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "10" in err and "2930" in err and err.count("\n") == 1
    assert main(["flatten", str(spot), "-o", str(out), "--turn-north", "99999"]) == 2
    assert "--turn-north 99999" in capsys.readouterr().err
    assert not out.exists() and sorted(tmp_path.iterdir()) == sorted([spot, bad])


@pytest.mark.parametrize("up, axis", [("y", 1), ("z", 2)])
def test_flatten_up_axis_is_the_flat_maps_north(spot, tmp_path, capsys, up, axis):
    # spot is y-up: with --up y its height runs up the flat map, with --up z its length
    pytest.importorskip("pyvista", reason="the flat map's figure needs the render extra")
    from conformap.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    mesh = tmp_path / "flat.obj"
    argv = ["flatten", str(spot), "-o", str(tmp_path / "f.png"), "--mesh", str(mesh), "--up", up, "--quality", "fast"]
    assert main(argv) == 0
    assert f"up axis:           {up} (given;" in capsys.readouterr().out  # (given, even where it is the default)
    V = read_mesh(spot).V
    latitude = read_mesh(mesh).V[: len(V), 1]
    assert np.corrcoef(V[:, axis], latitude)[0, 1] > 0.75


def test_the_up_axis_comes_from_the_format_or_the_meshs_shape():
    from conformap.render import up_axis

    V = gallery.bumpy_sphere(2)[0]
    assert up_axis("auto", "obj", V * [1, 1, 1.5])[0] == "z" and up_axis("auto", "stl", V * [1, 1.5, 1])[0] == "y"
    assert up_axis("auto", "obj", V)[0] == "y" and up_axis("auto", "stl", V)[0] == "z"  # (no shape says: the habit)
    assert up_axis("auto", "gltf", V * [1, 1, 3])[0] == "y" and up_axis("auto", "gifti", V * [1, 3, 1])[0] == "z"
    assert up_axis("x", "gltf", V) == ("x", "given")


@pytest.mark.parametrize("name, up", [("vaselion_choi", "z"), ("david_choi", "z"), ("spot", "y"), ("elephant", "y"),
                                      ("armadillo", "y"), ("decimated_max", "y"), ("bunny_closed", "y")])  # fmt: skip
def test_the_shared_statues_stand_up_by_default(name, up):
    from _common import SHARED
    from conformap.render import up_axis

    path = SHARED / f"{name}.obj"
    if not path.exists():
        pytest.skip(f"{path} is not here (../shared/meshes)")
    assert up_axis("auto", "obj", read_mesh(path).V)[0] == up  # (as each model was made: checked by eye)


def test_flatten_takes_the_up_axis_as_texture_and_render_do(tmp_path, capsys):
    from conformap.job import FlattenJob, TextureJob, resolved_up

    V, F = gallery.bumpy_sphere(2)
    path = tmp_path / "tall.obj"
    from conformap import write_mesh

    write_mesh(path, V * [1, 1, 2], F)
    mf = read_mesh(path)
    flat = resolved_up(FlattenJob(input=str(path), output="f.png"), mf)
    tex = resolved_up(TextureJob(input=str(path), output="t.glb"), mf)
    assert flat == tex and flat[0] == "z" and "2x as long along z" in flat[1]
