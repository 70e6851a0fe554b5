"""Offscreen rendering and the texture/render/demo/gallery commands (skipped where no renderer starts)."""

import json

import numpy as np
import pytest

from _common import DATA, photograph_top_and_middle
from conformap import gallery, read_mesh, sphere_map
from conformap.cli import main
from conformap.texture import grid_texture, load_image, texture_coordinates

pytest.importorskip("pyvista", reason="rendering needs the render extra (pyvista)")
from conformap.render import offscreen_available, render_surface, tile  # noqa: E402

OK, WHY = offscreen_available()
needs_renderer = pytest.mark.skipif(not OK, reason=WHY)


def _not_blank(img, min_fraction=0.05):
    """Share of pixels that differ from the white background."""
    fraction = float(np.mean(np.any(img < 245, axis=2)))
    assert fraction > min_fraction, f"image is nearly blank ({fraction:.3f} non-background)"
    return fraction


def test_tile_layout():
    a, b = np.zeros((4, 5, 3), np.uint8), np.full((2, 3, 3), 7, np.uint8)
    t = tile([a, b, a], columns=2)
    assert t.shape == (8, 10, 3) and (t[4:, 5:] == 255).all() and (t[:2, 5:8] == 7).all()


@needs_renderer
def test_render_textured_views_and_size(tmp_path):
    V, F = gallery.icosphere(3)
    t = texture_coordinates(V, F, sphere_map(V, F, north=0).S)
    img = render_surface(t.V, t.F, uv=t.UV, image=grid_texture(256), views=["front", (45, 30)], size=(160, 120),
                         path=tmp_path / "r.png")  # fmt: skip
    assert img.shape == (120, 320, 3)
    np.testing.assert_array_equal(load_image(tmp_path / "r.png"), img)
    _not_blank(img[:, :160]) and _not_blank(img[:, 160:])
    # the grid's dark lines show on the surface: more than two colours, and blue lines
    assert np.any((img[..., 2] > 90) & (img[..., 0] < 80))


@needs_renderer
def test_texture_is_not_mirrored():
    # Left half of the image red, right half blue. Seen from outside at longitude 0 with
    # north up, east (u just above 0: red) is on the right and west (u just below 1: blue)
    # on the left; a mirrored texture would swap them.
    img = np.zeros((64, 128, 3), np.uint8)
    img[:, :64] = (255, 0, 0)
    img[:, 64:] = (0, 0, 255)
    V, F = gallery.icosphere(4)
    t = texture_coordinates(V, F, V)
    view = render_surface(t.V, t.F, uv=t.UV, image=img, views=[(90, 0)], size=(200, 200))
    row = view[100].astype(int)
    left, right = row[60], row[140]
    assert right[0] > right[2] and left[2] > left[0], (left, right)  # u just above 0 (red) east of the seam


@needs_renderer
def test_scalar_colouring_has_a_colour_bar(tmp_path):
    V, F = gallery.bumpy_sphere(3)
    img = render_surface(V, F, scalars=V[:, 2], scalar_name="height", size=(300, 200))
    _not_blank(img)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50  # a colour ramp, not a flat colour


@needs_renderer
def test_texture_command_writes_glb_with_uv_and_image(tmp_path, capsys):
    trimesh = pytest.importorskip("trimesh")
    out = tmp_path / "spot.glb"
    argv = ["texture", str(DATA / "spot.obj"), "-o", str(out), "--checker", "--uv-scale", "2", "--json"]
    assert main(argv) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["max_u_span"] <= 1.0 and rep["pole_inside"] == 0 and rep["distortion"]["flipped"] == 0
    m = trimesh.load(out, force="mesh", process=False)
    assert m.visual.uv.shape == (rep["output_vertices"], 2)
    assert m.visual.material.baseColorTexture.size == (512, 256)
    vmap = np.loadtxt(tmp_path / "spot.vertex_map.txt", dtype=int)
    np.testing.assert_allclose(m.vertices, read_mesh(DATA / "spot.obj").V[vmap], atol=1e-6)


def test_texture_command_errors(tmp_path, capsys):
    assert main(["texture", str(DATA / "spot.obj"), "-o", str(tmp_path / "x.stl")]) == 2
    assert "unknown output format" in capsys.readouterr().err
    assert main(["texture", str(DATA / "spot.obj"), "-o", str(tmp_path / "x.glb"), "--image", "nope.png"]) == 2
    assert "ImageReadError" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@needs_renderer
def test_render_command_image_and_scalar(tmp_path, capsys):
    out = tmp_path / "r.png"
    assert main(["render", str(DATA / "spot.obj"), "-o", str(out), "--grid", "--view", "front", "30,20",
                 "--size", "200", "150"]) == 0  # fmt: skip
    img = load_image(out)
    assert img.shape == (150, 400, 3)
    _not_blank(img[:, :200])
    text = capsys.readouterr().out  # the map's report, as map and texture give it, and what it wrote
    assert (
        "degree:            +1.0" in text and "texture:           grid" in text and f"wrote:             {out}" in text
    )
    values = tmp_path / "height.txt"
    np.savetxt(values, read_mesh(DATA / "spot.obj").V[:, 2])
    assert main(["render", str(DATA / "spot.obj"), "-o", str(out), "--scalar", str(values)]) == 0
    _not_blank(load_image(out))
    text = capsys.readouterr().out
    assert "coloured by:       " in text and "wrote:             " in text
    assert main(["render", str(DATA / "spot.obj"), "-o", str(out), "--scalar", str(values), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["output"] == [str(out)] and rep["vertices"] == 2930 and rep["range"][0] < rep["range"][1]
    np.savetxt(values, np.ones(5))
    assert main(["render", str(DATA / "spot.obj"), "-o", str(out), "--scalar", str(values)]) == 2
    assert "5 values for a surface with 2930 vertices" in capsys.readouterr().err


@needs_renderer
def test_demo_writes_glb_and_png(tmp_path, capsys):
    trimesh = pytest.importorskip("trimesh")
    assert main(["demo", "-o", str(tmp_path), "--subdivisions", "3", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["distortion"]["flipped"] == 0 and rep["max_u_span"] <= 0.5
    g = trimesh.load(tmp_path / "demo.glb", force="mesh", process=False)
    assert g.visual.uv is not None and g.visual.material.baseColorTexture is not None
    top, middle = photograph_top_and_middle(tmp_path / "demo.glb")  # (upright, facing a glTF viewer)
    assert top[1] > 0.9 and middle[2] > 0.9
    _not_blank(load_image(tmp_path / "demo.png"), 0.1)
    assert main(["demo", "-o", str(tmp_path / "again"), "--subdivisions", "3"]) == 0  # the README's set-up: text
    text = capsys.readouterr().out
    assert "degree:            +1.0" in text and "texture:" in text and "wrote:" in text


@needs_renderer
def test_render_of_a_textured_gltf_shows_the_files_own_texture(tmp_path, capsys):
    pytest.importorskip("trimesh")
    from conformap.texture.export import write_png

    green = np.zeros((64, 128, 3), np.uint8)
    green[..., 1] = 200
    write_png(tmp_path / "green.png", green)
    glb = tmp_path / "spot.glb"
    assert main(["texture", str(DATA / "spot.obj"), "-o", str(glb), "--image", str(tmp_path / "green.png"), "-q",
                 "--quality", "fast"]) == 0  # fmt: skip
    assert main(["render", str(glb), "-o", str(tmp_path / "own.png"), "--json", "--size", "200", "160"]) == 0
    assert json.loads(capsys.readouterr().out)["texture"] == "own"
    assert main(["render", str(glb), "-o", str(tmp_path / "mapped.png"), "--map", "-q", "--size", "200", "160"]) == 0

    def green_share(path):  # (of the surface's pixels)
        r, g, b = np.moveaxis(load_image(path).astype(int), 2, 0)
        surface = (r < 245) | (g < 245) | (b < 245)
        return float(np.mean(((g > r + 40) & (g > b + 40))[surface]))

    assert green_share(tmp_path / "own.png") > 0.5 > 0.1 > green_share(tmp_path / "mapped.png")  # (the photograph)


@pytest.mark.slow
@needs_renderer
def test_gallery_regenerates_the_seven_experiments_and_the_trade_off(tmp_path, capsys):
    assert main(["gallery", "-o", str(tmp_path), "--size", "200", "180"]) == 0
    names = sorted(p.name for p in tmp_path.glob("fig*.png"))
    assert names == ["fig1_synthetic.png", "fig2_tooth.png", "fig3_vase.png", "fig4_brain.png", "fig5_poles.png",
                     "fig6_resolutions.png", "fig7_affine.png", "fig8_balance.png", "fig9_baked.png"]  # fmt: skip
    for name in names:
        _not_blank(load_image(tmp_path / name))
    html = (tmp_path / "index.html").read_text()
    assert all(n in html for n in names) and html.count("<figcaption>") == 9 and "flipped 0" in html

    def middle(name):  # (the mean colour where the first 200x180 panel shows the tooth's crown)
        return load_image(tmp_path / name)[40:70, 85:115].reshape(-1, 3).mean(axis=0)

    # figure 6's front shows what figure 2's does (the photograph's middle), not a sliver of it
    assert np.abs(middle("fig6_resolutions.png") - middle("fig2_tooth.png")).max() < 40
    assert "32512 triangles" in html or "32512, " in html


def test_texture_never_overwrites_the_users_image_and_writes_all_or_nothing(tmp_path, capsys, monkeypatch):
    import pathlib
    import shutil

    from conformap.texture.export import png_bytes

    src = tmp_path / "spot.obj"
    shutil.copy(DATA / "spot.obj", src)
    scratch = tmp_path / "scratch"  # which name T.obj's texture gets (trimesh's choice, by version)
    scratch.mkdir()
    assert main(["texture", str(src), "-o", str(scratch / "T.obj"), "--quality", "fast", "-q"]) == 0
    (png,) = [p.name for p in scratch.iterdir() if p.suffix == ".png"]
    shutil.rmtree(scratch)
    capsys.readouterr()
    image = tmp_path / png  # the user's image, named as T.obj's texture would be
    image.write_bytes(png_bytes(grid_texture(64)))
    before = image.read_bytes()
    assert main(["texture", str(src), "-o", str(tmp_path / "T.obj"), "--image", str(image), "-q"]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err and image.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([png, "spot.obj"])
    # A set written once; a second run failing on its second file leaves the first set as it was.
    out = tmp_path / "out"
    out.mkdir()
    assert main(["texture", str(src), "-o", str(out / "S.obj"), "--quality", "fast", "-q"]) == 0
    capsys.readouterr()
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    assert {"S.obj", "S.mtl", "S.vertex_map.txt"} <= set(old) and len(old) == 4  # and the texture
    real, calls = pathlib.Path.write_bytes, []

    def full_disk(self, data):
        calls.append(self)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(self, data)

    monkeypatch.setattr(pathlib.Path, "write_bytes", full_disk)
    assert main(["texture", str(src), "-o", str(out / "S.obj"), "--grid", "--quality", "fast", "-q"]) == 2
    assert "No space left" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old  # nothing new, nothing replaced, no .tmp


@pytest.mark.parametrize("flag", [["--uv-scale", "nan"], ["--uv-rotate", "inf"], ["--uv-shift", "0", "nan"]])
def test_non_finite_uv_changes_are_refused(flag, capsys):
    assert main(["texture", str(DATA / "spot.obj"), "-o", "x.glb", *flag]) == 2
    err = capsys.readouterr().err
    assert "not a finite number" in err and err.count("\n") == 1


@needs_renderer
@pytest.mark.parametrize(
    "command", [["render", "--size", "64", "48"], ["texture"], ["flatten", "--size", "200", "100"]]
)
def test_no_vtk_line_on_stderr(command, tmp_path):
    import subprocess
    import sys

    suffix = {"render": ".png", "texture": ".glb", "flatten": ".png"}[command[0]]
    out = tmp_path / f"x{suffix}"
    argv = [sys.executable, "-m", "conformap", command[0], str(DATA / "spot.obj"), "-o", str(out), *command[1:],
            "--quality", "fast", "-q"]  # fmt: skip
    r = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "vtk" not in r.stderr.lower() and r.stderr.strip() == "", r.stderr


def test_inside_view_caps_the_cut_with_its_section():
    # the cut through a sphere is a disk; through a shell (a sphere inside a sphere, inner one
    # turned inwards, like a vase's wall) a ring: the cap fills the section and leaves the hole
    import pyvista as pv

    from conformap.render import _cut_cap

    S, F = gallery.icosphere(4)
    outer = pv.PolyData(S, np.hstack([np.full((len(F), 1), 3), F]).ravel())
    shell = outer.merge(pv.PolyData(0.5 * S, np.hstack([np.full((len(F), 1), 3), F[:, ::-1]]).ravel()))
    for mesh, area in ((outer, np.pi), (shell, np.pi * (1 - 0.25))):
        rim = mesh.slice(normal=(0.3, -0.2, 1.0), origin=(0.0, 0.0, 0.0))
        cap = _cut_cap(pv, rim)
        assert cap is not None
        assert cap.area == pytest.approx(area, rel=0.02)


@needs_renderer
@pytest.mark.slow
def test_ctrl_c_at_any_moment_of_a_render_is_one_line(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    for k in range(16):  # (from the start through VTK's loading and the panels: once a segfault or an ImportError)
        p = subprocess.Popen([sys.executable, "-m", "conformap", "render", str(DATA / "spot.obj"), "-o",
                              str(tmp_path / "r.png")], stderr=subprocess.PIPE, text=True)  # fmt: skip
        time.sleep(0.4 + 0.12 * k)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        assert p.returncode in (0, 130) and len(err.strip().splitlines()) <= 1 and "Traceback" not in err, (k, err)
