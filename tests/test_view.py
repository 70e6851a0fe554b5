"""The viewer: one HTML file, self-contained, whose data are the map's; in a real browser (headless
Chromium, driven by Playwright through the system's browser) it draws, morphs, picks and labels."""

import base64
import gzip
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from _common import DATA, ROOT
from conformap import gallery, read_mesh, sphere_map, write_mesh
from conformap.render import colour_range
from conformap.texture import texture_coordinates
from conformap.view import view_html

#: Where the tests leave screenshots for a person to look at (ignored by git).
ARTIFACTS = ROOT / ".test-artifacts" / "view"
#: CI sets this: a missing browser or driver fails the browser tests instead of skipping them.
REQUIRE = os.environ.get("CONFORMAP_REQUIRE_BROWSER") == "1"


def _data(page: str) -> dict:
    text = re.search(r'<script id="conformap-data" type="application/json">(.*?)</script>', page, re.S).group(1)
    return json.loads(text.replace("<\\/", "</"))


def _array(b64: str, dtype) -> np.ndarray:
    return np.frombuffer(gzip.decompress(base64.b64decode(b64)), dtype=dtype)


def _state(s: dict, width: int = 3) -> np.ndarray:
    q = _array(s["q"], "<u2").reshape(-1, width).astype(float)
    return np.asarray(s["lo"]) + q / 65535 * (np.asarray(s["hi"]) - np.asarray(s["lo"]))


def _spot_page(**kw):
    mf = read_mesh(DATA / "spot.obj")
    m = sphere_map(mf.V, mf.F, quality="fast")
    t = texture_coordinates(mf.V, mf.F, m.S)
    overlay = mf.V[:, 1] * 10
    page = view_html(
        t.V, t.F, m.S[t.vertex_map], UV=t.UV, vertex_map=t.vertex_map, overlays={"height": overlay[t.vertex_map]}, **kw
    )
    return page, t, m, overlay


def test_the_page_needs_no_network():
    page, *_ = _spot_page()
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', page, re.S).group(1))["imports"]
    assert set(imports) == {"three", "three/addons/controls/OrbitControls.js"}
    assert all(url.startswith("data:text/javascript;base64,") for url in imports.values())
    outside = re.findall(r'(?:src|href)\s*=\s*["\']?(?!data:)[a-z]+://', page.split("</script>")[-1])
    assert not outside


def test_the_pages_arrays_are_the_maps():
    page, t, m, overlay = _spot_page()
    d = _data(page)
    n = len(t.V)
    assert d["vertices"] == n and d["input_vertices"] == len(m.S)
    step = lambda s: (np.asarray(s["hi"]) - np.asarray(s["lo"])) / 65535  # noqa: E731
    assert np.all(np.abs(_state(d["states"]["sphere"]) - m.S[t.vertex_map]) <= step(d["states"]["sphere"]))
    assert np.array_equal(_array(d["faces"], "<u4").reshape(-1, 3), t.F)
    copies = _array(d["copies"], "<u4")
    assert np.array_equal(np.r_[np.arange(n - len(copies)), copies], t.vertex_map)
    (o,) = d["overlays"]
    assert np.array_equal(_array(o["values"], "<f4"), overlay[t.vertex_map].astype("<f4"))
    assert (o["lo"], o["hi"]) == colour_range(overlay[t.vertex_map])[0] and o["label"] == "height"
    # the surface state: centred, in the unit ball
    surface = _state(d["states"]["surface"])
    assert np.linalg.norm(surface, axis=1).max() <= 1 + 1e-4


@pytest.mark.needs("PIL")
def test_write_viewer_maps_the_surface_when_no_map_is_given(tmp_path):
    import conformap

    V, F = gallery.bumpy_sphere(2)
    path = conformap.write_viewer(tmp_path / "ball.html", V, F, flat=True, overlays={"x": V[:, 0]})
    d = _data(path.read_text())
    assert set(d["states"]) == {"surface", "sphere", "flat"} and d["input_vertices"] == len(V)
    labels = [o["label"] for o in d["overlays"]]
    assert labels == ["mean curvature", "angle distortion (degrees)", "areal distortion (log2)", "x"]
    assert "0 flipped triangles" in path.read_text()


@pytest.mark.needs("PIL")
def test_the_page_turns_the_sphere_up_and_knows_the_maps_own_frame(tmp_path):
    from conformap.cli import main

    out = tmp_path / "spot.html"
    assert main(["view", str(DATA / "spot.obj"), "-o", str(out), "--up", "y", "--quality", "fast", "-q"]) == 0
    d = _data(out.read_text())
    drawn = _state(d["states"]["sphere"])
    S = drawn @ np.asarray(d["frame"]).T  # (what a click reads: the map's own point)
    V = read_mesh(DATA / "spot.obj").V
    top = int(np.argmax(V[:, 1]))  # (the default north pole: the highest vertex along up)
    assert S[top, 2] > 1 - 1e-4 and drawn[top, 1] > 1 - 1e-4  # (north in the map, up on the screen)
    assert d["target"] == "sphere" and d["state_names"] == ["surface", "sphere"]


def test_an_open_surface_morphs_into_its_disk(tmp_path):
    from conformap.cli import main

    write_mesh(tmp_path / "face.obj", *gallery.face_patch())
    out = tmp_path / "face.html"
    assert main(["view", str(tmp_path / "face.obj"), "-o", str(out), "--flat", "-q"]) == 0
    d = _data(out.read_text())
    P = _state(d["states"]["sphere"]) @ np.asarray(d["frame"]).T
    assert d["target"] == "disk" and d["state_names"] == ["surface", "disk map"]  # (no flat map: it is one)
    assert np.abs(P[:, 2]).max() < 1e-4 and np.linalg.norm(P[:, :2], axis=1).max() < 1 + 1e-4
    assert [o["label"] for o in d["overlays"]] == ["mean curvature"]


def _torus_file(tmp_path):
    path = tmp_path / "torus.obj"
    write_mesh(path, *gallery.torus())
    return path


@pytest.mark.parametrize("case", ["overlay", "twins", "genus", "suffix", "sphere"])
def test_bad_view_input_is_one_line_and_no_file(tmp_path, capsys, case):
    from conformap.cli import main

    out = tmp_path / "view.html"
    args = ["view", str(DATA / "spot.obj"), "-o", str(out), "--quality", "fast"]
    if case == "overlay":
        np.save(tmp_path / "short.npy", np.zeros(10))
        args += ["--overlay", str(tmp_path / "short.npy")]
    elif case == "twins":  # (two overlays the page would name alike)
        n = len(read_mesh(DATA / "spot.obj").V)
        for d in ("a", "b"):
            (tmp_path / d).mkdir()
            np.save(tmp_path / d / "sulc.npy", np.zeros(n))
        args += ["--overlay", str(tmp_path / "a" / "sulc.npy"), str(tmp_path / "b" / "sulc.npy")]
    elif case == "genus":
        args[1] = str(_torus_file(tmp_path))
    elif case == "suffix":
        args[3] = str(tmp_path / "view.png")
    else:
        write_mesh(tmp_path / "ball.obj", *gallery.icosphere(2))
        args += ["--sphere", str(tmp_path / "ball.obj")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Error" in err
    assert not out.exists() and not (tmp_path / "view.png").exists()


@pytest.mark.needs("PIL")
def test_a_sphere_file_is_shown_as_given(tmp_path, capsys):
    from conformap.cli import main

    V, F = gallery.bumpy_sphere(3)
    S = sphere_map(V, F, quality="fast").S
    write_mesh(tmp_path / "bumpy.obj", V, F)
    write_mesh(tmp_path / "bumpy.sphere.obj", 100 * S + 5, F)  # (any centre and radius)
    out = tmp_path / "view.html"
    np.save(tmp_path / "height.npy", V[:, 2])
    args = ["view", str(tmp_path / "bumpy.obj"), "--sphere", str(tmp_path / "bumpy.sphere.obj"), "-o", str(out)]
    assert main([*args, "--overlay", str(tmp_path / "height.npy")]) == 0
    d = _data(out.read_text())
    shown = _state(d["states"]["sphere"])[: len(V)]
    assert np.abs(np.linalg.norm(shown, axis=1) - 1).max() < 1e-3
    assert d["overlays"][-1]["label"] == "height.npy"  # (an overlay file is named by its name)


@pytest.mark.needs("PIL", "trimesh")
def test_a_textured_gltf_shows_its_own_texture(tmp_path, capsys):
    from conformap.cli import main

    glb = tmp_path / "spot.glb"
    assert main(["texture", str(DATA / "spot.obj"), "-o", str(glb), "--checker", "--quality", "fast", "-q"]) == 0
    out = tmp_path / "view.html"
    assert main(["view", str(glb), "-o", str(out), "--quality", "fast"]) == 0
    d = _data(out.read_text())
    assert d["texture_name"] == "the file's own texture" and d["shown"] is None
    n = len(read_mesh(glb).V)
    assert d["input_vertices"] == n < d["vertices"]  # (the file's seam copies, drawn as stored)


# --- in a real browser -----------------------------------------------------------------------


def _chromium() -> str | None:
    for name in (os.environ.get("CONFORMAP_BROWSER"), "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


@pytest.fixture(scope="module")
def browser():
    """Chromium through Playwright (the test extra); without a browser on PATH a skip, or where CI
    asks for one (CONFORMAP_REQUIRE_BROWSER=1), a failure."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("needs playwright, not installed (pip install 'conformap[test]')")
    exe = _chromium()
    if exe is None:
        why = "no Chromium or Chrome on PATH (apt-get install chromium, or set CONFORMAP_BROWSER)"
        if REQUIRE:
            pytest.fail(f"CONFORMAP_REQUIRE_BROWSER is set but {why}")
        pytest.skip(why)
    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=exe,
            args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--proxy-server=127.0.0.1:9"],
        )
        yield b
        b.close()


class Opened:
    """A page of the viewer open in the browser, with what it logged and asked of the network."""

    def __init__(self, browser, path: Path, size=(900, 700), background: str | None = "ff00ff"):
        self.errors, self.requests = [], []
        self.page = browser.new_page(viewport={"width": size[0], "height": size[1]})
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type in ("error", "warning") else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        local = ("file:", "data:", "blob:")
        self.page.on("request", lambda r: None if r.url.startswith(local) else self.requests.append(r.url))
        # (magenta: a colour no mesh here has, for the tests to tell the mesh from the background)
        self.page.goto(path.as_uri() + (f"?background={background}" if background else ""))
        self.page.wait_for_selector("body[data-ready]", timeout=60_000)

    def shot(self, path: Path | None = None, bare: bool = False) -> np.ndarray:
        import io

        from PIL import Image

        hide = "for (const id of ['panel', 'pick', 'bar']) document.getElementById(id).style.visibility = '{}'"
        if bare:  # (the picture alone, without the panels over it)
            self.page.evaluate(hide.format("hidden"))
        png = self.page.screenshot(path=None if path is None else str(path))
        if bare:
            self.page.evaluate(hide.format(""))
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    def morph(self, value: float) -> None:
        self.page.locator("#morph").fill(str(round(100 * value)))


def _mesh_pixels(img: np.ndarray) -> np.ndarray:
    """The pixels not of the background (magenta, as :class:`Opened` asks for)."""
    return np.abs(img - np.array([255, 0, 255])).sum(axis=2) > 30


@pytest.fixture(scope="module")
def spot_view(browser, tmp_path_factory):
    pytest.importorskip("PIL", reason="needs PIL (pip install 'conformap[texture]')")
    from conformap.texture import grid_texture
    from conformap.texture.export import png_bytes

    folder = tmp_path_factory.mktemp("view") / "a folder ä ü"
    folder.mkdir()
    page, t, m, overlay = _spot_page(image_png=png_bytes(grid_texture()), up=(0, 1, 0), front=(0, 0, 1))
    (folder / "spot view.html").write_text(page, encoding="utf-8")
    opened = Opened(browser, folder / "spot view.html")
    yield opened, t, overlay, m
    opened.page.close()


def test_the_page_opens_from_disk_offline_without_errors(spot_view):
    opened, *_ = spot_view
    assert opened.errors == [] and opened.requests == []
    img = opened.shot()
    colours = len(np.unique(img.reshape(-1, 3), axis=0))
    assert colours > 200 and 0.02 < _mesh_pixels(img).mean() < 0.9  # (not blank: the mesh is there, shaded)


def test_the_slider_turns_the_surface_into_a_round_sphere(spot_view):
    opened, *_ = spot_view
    opened.morph(0)
    surface = _mesh_pixels(opened.shot(bare=True))
    opened.morph(1)
    sphere = _mesh_pixels(opened.shot(bare=True))
    opened.morph(0)
    assert np.mean(surface != sphere) > 0.05
    rows, cols = np.nonzero(sphere)
    h, w = np.ptp(rows) + 1, np.ptp(cols) + 1
    assert abs(h - w) <= 0.03 * max(h, w)  # as tall as wide
    assert sphere.sum() / (h * w) == pytest.approx(np.pi / 4, abs=0.03)  # and a disk in its box


def test_a_click_names_the_vertex_under_the_cursor(spot_view):
    opened, t, _, m = spot_view
    opened.morph(0)
    rows, cols = np.nonzero(_mesh_pixels(opened.shot(bare=True)))
    opened.page.reload()
    opened.page.wait_for_selector("body[data-ready]")
    x, y = float(np.median(cols)), float(np.median(rows))
    opened.page.mouse.click(x, y)
    pick = opened.page.locator("#pick")
    vertex, output = int(pick.get_attribute("data-vertex")), int(pick.get_attribute("data-output"))
    assert f"vertex {vertex}" in pick.text_content() and t.vertex_map[output] == vertex
    latitude = float(re.search(r"latitude (-?[0-9.]+)°", pick.text_content()).group(1))
    assert latitude == pytest.approx(np.degrees(np.arcsin(m.S[vertex, 2])), abs=0.01)
    sx, sy = opened.page.evaluate(f"window.conformapView.screenOf({output})")
    assert np.hypot(sx - x, sy - y) < 20  # (a corner of the triangle under the cursor)


def test_the_colour_bar_gives_the_overlays_range(spot_view):
    opened, t, overlay, _ = spot_view
    opened.page.select_option("#colour", "overlay0")
    (lo, hi), _ = colour_range(overlay[t.vertex_map])
    assert float(opened.page.locator("#bar-lo").text_content()) == pytest.approx(lo, rel=1e-3)
    assert float(opened.page.locator("#bar-hi").text_content()) == pytest.approx(hi, rel=1e-3)
    assert opened.page.locator("#bar-name").text_content() == "height"
    plain = opened.shot()
    opened.page.select_option("#colour", "texture")
    assert np.mean(np.abs(opened.shot() - plain).sum(axis=2) > 30) > 0.01


@pytest.mark.slow
def test_the_brains_viewer_at_three_slider_values(browser, tmp_path):
    """Screenshots of the 151k-vertex brain's viewer for a person to look at; the page within 15 MB."""
    pytest.importorskip("PIL", reason="needs PIL (pip install 'conformap[texture]')")
    from _common import shared_mesh
    from conformap.cli import main

    out = tmp_path / "brain.html"
    assert main(["view", str(shared_mesh("brain_rh_white_pycortex_S1")), "-o", str(out), "--flat", "-q"]) == 0
    assert out.stat().st_size <= 15_000_000
    opened = Opened(browser, out, background=None)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    pictures = []
    for value in (0, 0.5, 1):
        opened.morph(value)
        pictures.append(opened.shot(ARTIFACTS / f"brain_{value}.png"))
    assert opened.errors == [] and all(len(np.unique(p.reshape(-1, 3), axis=0)) > 200 for p in pictures)
    assert np.mean(np.abs(pictures[0] - pictures[2]).sum(axis=2) > 30) > 0.05
