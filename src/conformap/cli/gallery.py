"""Regenerate the paper's seven experiments from built-in surfaces, with an index.html.

Figure 1: a texture on a synthetic surface. Figure 2: a picture on a tooth-like
surface. Figure 3: a vase with sharp edges, outside and inside. Figure 4: a real
brain (pycortex's S1, shipped decimated) coloured by mean curvature, its sphere and its flat
(latitude/longitude) map, one colour bar for the three.
Figure 5: latitude/longitude grids of two orthogonal pole choices. Figure 6: one
surface decimated (VTK quadric decimation) to 32512, 8128, 2032 and 508 triangles,
the texture staying put. Figure 7: affine changes of the texture. Figure 8 (the paper's
5.3): a statue (Spot) textured at balance 0, 0.5 and 1, from conformal to area-preserving.
Figure 9 (its 5.2): a coarse brain, plain and with the shading of its fine original baked in.
Needs the ``all`` extra (and ``bake``).
"""

from __future__ import annotations

import argparse
import html
import time
from pathlib import Path
from typing import Any

import numpy as np

from conformap import gallery as surfaces
from conformap._exceptions import MeshWriteError
from conformap._ranges import image_size
from conformap.cli._report import Progress, add_progress_args
from conformap.io.files import write_bytes
from conformap.job.texture import upright_poles
from conformap.maps.sphere import sphere_map

HELP = "regenerate the paper's experiments (and its 5.2's baking and 5.3's trade-off) as images and an index.html"

DECIMATION_TARGETS = (32512, 8128, 2032, 508)


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the images and index.html")
    p.add_argument("--size", type=int, nargs=2, default=(420, 380), metavar=("W", "H"), help="pixels per view")
    add_progress_args(p)


def _figure1(kit: _Kit):
    """Figure 1: checkerboard on a bumpy sphere."""
    from conformap.render import render_surface, tile

    size, mapped = kit.size, kit.mapped
    V, F = surfaces.bumpy_sphere(5)
    m, t = mapped(V, F)
    img = tile(
        [
            render_surface(t.V, t.F, uv=t.UV, image=kit.checker, views=[(30, 20)], size=size, title="the surface"),
            render_surface(
                m.S[t.vertex_map], t.F, uv=t.UV, image=kit.checker, views=[(30, 20)], size=size, title="its sphere"
            ),
        ]
    )
    return (
        "fig1_synthetic.png",
        img,
        m,
        "Figure 1. A checkerboard on a synthetic bumpy surface (left) through its conformal "
        "map to the sphere (right): the squares stay square where the map preserves "
        "angles.",
    )


def _figure2(kit: _Kit):
    """Figure 2: a photograph on a tooth."""
    from conformap.render import render_surface

    size, mapped = kit.size, kit.mapped
    V, F = surfaces.tooth(5)
    m, t = mapped(V, F, normalize="area", **upright_poles(V, "z"))  # (the photograph's middle at the front)
    views = ["front", (90, 10), (200, -25)]
    img = render_surface(t.V, t.F, uv=t.UV, image=kit.photo, views=views, size=size, title="three sides")
    return (
        "fig2_tooth.png",
        img,
        m,
        "Figure 2. A photograph (Grace Hopper, public domain, shipped with matplotlib) mapped onto "
        "a molar-like surface with four cusps and two roots, seen from three sides "
        "(area-balanced normalisation).",
    )


def _figure3(kit: _Kit):
    """Figure 3: a vase, outside and inside."""
    from conformap.render import render_surface, tile

    size, mapped = kit.size, kit.mapped
    V, F = surfaces.vase()
    m, t = mapped(V, F, north=0, south=len(V) - 1, normalize="area")  # base and inner-floor centres
    img = tile(
        [
            render_surface(t.V, t.F, uv=t.UV, image=kit.checker, views=[(0, 15)], size=size, title="outside"),
            render_surface(
                t.V, t.F, uv=t.UV, image=kit.checker, views=[(0, 25)], size=size, inside=True, title="cut open: inside"
            ),
        ]
    )
    return (
        "fig3_vase.png",
        img,
        m,
        "Figure 3. A closed thick-walled vase with sharp edges (base, lip, rim), textured outside "
        "(left) and cut open to show the same texture continuing on the inner wall "
        "(right).",
    )


def _figure4(kit: _Kit):
    """Figure 4: a real brain (pycortex S1, decimated) coloured by mean curvature, its sphere and its flat map."""
    from conformap.linalg.laplacian import mean_curvature
    from conformap.render import flat_figure

    V, F = surfaces.pycortex_brain()
    H = mean_curvature(V, F)
    m = sphere_map(V, F, normalize="area")  # oriented like the brain: superior at the north
    w, h = kit.size
    img = flat_figure(
        V,
        F,
        m.S,
        H,
        projection="latlong",
        label="mean curvature H (1/mm)",
        views=[(90.0, 0.0)],
        size=(int(0.75 * w), h),
    )
    return (
        "fig4_brain.png",
        img,
        m,
        "Figure 4. A right-hemisphere white-matter surface (pycortex's subject S1, decimated to 10k "
        "vertices) coloured by mean curvature H (red: gyral crowns, blue: sulcal fundi), seen from "
        "the side, its conformal sphere (area-normalised, oriented like the brain: superior at the "
        "north) and the flat latitude/longitude map of the sphere, with one colour bar.",
    )


def _figure5(kit: _Kit):
    """Figure 5: orthogonal grids with two pole choices."""
    from conformap.render import render_surface, tile

    size, mapped = kit.size, kit.mapped
    V, F = surfaces.ellipsoid((1.4, 1.0, 0.8), 5)
    top, side = int(np.argmax(V[:, 2])), int(np.argmax(V[:, 0]))
    panels = []
    first = None
    for north, title in ((top, "north at the top"), (side, "north at one end")):
        m, t = mapped(V, F, north=north)
        first = m if first is None else first
        panels.append(render_surface(t.V, t.F, uv=t.UV, image=kit.grid, views=[(35, 25)], size=size, title=title))
    return (
        "fig5_poles.png",
        tile(panels),
        first,
        "Figure 5. Latitude/longitude grids (every 15 degrees; red: equator and prime meridian) of "
        "two maps of one ellipsoid, with the north pole at its top (left) and at the end of its "
        "long axis (right): the grid lines meet at right angles because the maps are "
        "conformal.",
    )


def _figure6(kit: _Kit):
    """Figure 6: one surface at four resolutions."""
    from conformap.render import render_surface, tile

    size, mapped = kit.size, kit.mapped
    panels, sizes, first = [], [], None
    for V, F in _decimated(surfaces.tooth(6), DECIMATION_TARGETS):
        # (the meridian, the image's seam, at the back: the photograph's middle faces the front, as in figure 2)
        anchors = [np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, -5.0]), np.array([0.0, 5.0, 0.0])]
        north, south, meridian = (int(np.argmin(np.linalg.norm(V - a, axis=1))) for a in anchors)
        m, t = mapped(V, F, north=north, south=south, meridian=meridian, normalize="area")
        first = m if first is None else first
        sizes.append(len(F))
        panels.append(
            render_surface(t.V, t.F, uv=t.UV, image=kit.photo, views=["front"], size=size, title=f"{len(F)} triangles")
        )
    return (
        "fig6_resolutions.png",
        tile(panels),
        first,
        "Figure 6. The tooth decimated by VTK's quadric decimation to "
        f"{', '.join(map(str, sizes))} triangles, each mapped separately with the same poles "
        "(nearest vertices to fixed points): the picture stays in place.",
    )


def _figure7(kit: _Kit):
    """Figure 7: affine changes of the texture."""
    from conformap.render import render_surface, tile
    from conformap.texture import affine_uv

    size, mapped = kit.size, kit.mapped
    V, F = surfaces.bumpy_sphere(4)
    m, t = mapped(V, F)
    changes = [
        ("as mapped", {}),
        ("scaled x2", {"scale": 2.0}),
        ("rotated 30 deg", {"rotate": 30.0}),
        ("shifted (0.25, 0.1)", {"shift": (0.25, 0.1)}),
    ]
    panels = [
        render_surface(t.V, t.F, uv=affine_uv(t.UV, **kw), image=kit.checker, views=[(30, 20)], size=size, title=label)
        for label, kw in changes
    ]
    return (
        "fig7_affine.png",
        tile(panels, columns=4),
        m,
        "Figure 7. Affine changes of the texture coordinates: as mapped, scaled, rotated about the image centre "
        "and shifted.",
    )


#: The balances of figure 8, from conformal to area-preserving.
BALANCES = (0.0, 0.5, 1.0)


def _figure8(kit: _Kit):
    """Figure 8 (the paper's 5.3): a statue textured at three balances."""
    from conformap.render import render_surface, tile

    V, F = surfaces.spot()
    panels, first = [], None
    for balance in BALANCES:
        m, t = kit.mapped(V, F, balance=balance, **upright_poles(V, "y"))
        first = m if first is None else first
        d = m.distortion()
        title = f"balance {balance:g}: area {d['log_area_mean_abs']:.2f}, angle {d['angle_mean']:.1f} deg"
        panels.append(
            render_surface(
                t.V, t.F, uv=t.UV, image=kit.checker, views=["side"], size=kit.size, up="y", title=title, labels=False
            )
        )
    return (
        "fig8_balance.png",
        tile(panels, columns=len(BALANCES)),
        first,
        "Figure 8 (the paper's 5.3). Spot (Keenan Crane, CC0) under one checkerboard at balance 0 "
        "(conformal: square cells, small on the head and large on the body, which the map crowds "
        "into a small part of the sphere), 0.5 (half the area error removed) and 1 (area-preserving: "
        "cells of one size, sheared); each title gives the mean |log area ratio| and the mean "
        "corner-angle error, every map bijective.",
    )


#: Figure 9's coarse copy of the brain: this many triangles (of its 20,000).
COARSE_FACES = 2000
#: Figure 9's lights, from the side its panels look at (-y) and above: (direction, intensity).
FIGURE9_LIGHTS = (((0.3, -1.0, 0.6), 0.75), ((-0.6, -0.6, -0.2), 0.25))


def _figure9(kit: _Kit):
    """Figure 9 (the paper's 5.2): a coarse mesh, plain and with shading baked from its fine original."""
    from conformap.render import render_surface, tile
    from conformap.texture.bake import bake

    V, F = surfaces.pycortex_brain()
    ((Vc, Fc),) = _decimated((V, F), [COARSE_FACES])
    m, t = kit.mapped(Vc, Fc, balance=1.0)  # (even areas: every part of the surface gets its texels)
    lit = bake(t.V, t.F, t.UV, 1024, layers=["lighting"], source=(V, F), lights=FIGURE9_LIGHTS).images["lighting"]
    image = np.round(lit * 255).astype(np.uint8)
    view, size = [(0, 0)], kit.size  # (the lateral side)
    panels = [
        render_surface(Vc, Fc, views=view, size=size, title=f"coarse: {len(Fc)} triangles", labels=False),
        render_surface(
            t.V, t.F, uv=t.UV, image=image, views=view, size=size, lit=False, title="shading baked", labels=False
        ),
        render_surface(V, F, views=view, size=size, title=f"the original: {len(F)}", labels=False),
    ]
    return (
        "fig9_baked.png",
        tile(panels, columns=3),
        m,
        f"Figure 9 (the paper's 5.2). Shading computed on the texture grid: the real brain of figure 4 "
        f"decimated to {len(Fc)} triangles (left), the same coarse mesh with the lighting of its "
        f"{len(F)}-triangle original baked into a 1024 x 1024 texture through its map (balance 1, "
        "so that every part gets its texels), shown unlit (middle), and the original (right).",
    )


FIGURES = [
    ("figure 1: checkerboard on a bumpy sphere", _figure1),
    ("figure 2: a photograph on a tooth", _figure2),
    ("figure 3: a vase, outside and inside", _figure3),
    ("figure 4: a brain, its sphere and its flat map", _figure4),
    ("figure 5: orthogonal grids with two pole choices", _figure5),
    ("figure 6: one surface at four resolutions", _figure6),
    ("figure 7: affine changes of the texture", _figure7),
    ("figure 8: angle against area, three balances", _figure8),
    ("figure 9: shading baked from a fine mesh onto a coarse one", _figure9),
]


class _Kit:
    """What every figure uses: the panel size, the three textures and the map + texture coordinates."""

    def __init__(self, size: tuple[int, int]):
        from conformap.texture import checkerboard, grid_texture, photo_texture

        self.size = size
        self.photo, self.checker, self.grid = photo_texture(), checkerboard(), grid_texture()

    @staticmethod
    def mapped(V, F, **kw):
        from conformap.texture import texture_coordinates

        north = kw.pop("north", int(np.argmax(V[:, 2])))
        m = sphere_map(V, F, north=north, **kw)
        return m, texture_coordinates(V, F, m.S)


def _stats(m) -> dict[str, float]:
    d = m.distortion()
    keys = ("flipped", "angle_mean", "angle_max", "log_area_mean_abs")
    return {k: d[k] for k in keys} | {"vertices": len(m.V), "faces": len(m.F)}


def _figures(size: tuple[int, int], progress) -> list[dict[str, Any]]:
    from conformap.texture.export import write_png

    kit = _Kit(size)
    figs: list[dict[str, Any]] = []
    for label, make in FIGURES:
        progress(label)
        file, img, m, caption = make(kit)
        figs.append({"file": file, "img": img, "stats": _stats(m), "caption": caption, "writer": write_png})
        figs[-1]["view"] = _viewer(m, kit, caption.split(".")[0])
    return figs


def _viewer(m, kit: _Kit, title: str) -> bytes:
    """The page of :mod:`conformap.view` for a figure's (first) surface, the grid on it."""
    from conformap.job import map_report
    from conformap.render import up_axis
    from conformap.texture import texture_coordinates
    from conformap.view import report_lines, viewer_page

    t = texture_coordinates(m.V, m.F, m.S)
    up = up_axis("auto", None, m.V)[0]
    page = viewer_page(m.V, m.F, m.S, uv=t, image=kit.grid, flat=True, title=title,
                       summary=report_lines(map_report(m)), up=up)  # fmt: skip
    return page.encode("utf-8")


def _decimated(mesh: tuple[np.ndarray, np.ndarray], targets) -> list[tuple[np.ndarray, np.ndarray]]:
    """The surface decimated to about each target triangle count (VTK quadric decimation)."""
    from conformap.mesh.checks import validate
    from conformap.render import pyvista

    pv = pyvista()
    V, F = mesh
    poly = pv.PolyData(V, np.hstack([np.full((len(F), 1), 3), F]).ravel())
    out = []
    for target in targets:
        d = poly.decimate(1.0 - target / len(F)).triangulate()
        Vd, Fd = np.asarray(d.points, dtype=float), d.faces.reshape(-1, 4)[:, 1:]
        if not validate(Vd, Fd).valid:
            raise MeshWriteError(f"decimation to {target} triangles did not give a valid genus-0 mesh")
        out.append((Vd, Fd))
    return out


def _view_file(image: str) -> str:
    """The viewer page beside a figure's image: ``fig1_synthetic.png`` -> ``fig1_synthetic.view.html``."""
    return image.rsplit(".", 1)[0] + ".view.html"


def _index_html(figs: list[dict[str, Any]], seconds: float) -> str:
    rows = []
    for f in figs:
        s = f["stats"]
        figures = (
            f"{s['vertices']} vertices, {s['faces']} triangles; flipped {s['flipped']}; corner-angle error mean "
            f"{s['angle_mean']:.2f}, max {s['angle_max']:.2f} degrees; "
            f"mean |log area ratio| {s['log_area_mean_abs']:.3f}"
        )
        view = f'<a href="{html.escape(_view_file(f["file"]))}">the surface in the viewer</a>'
        rows.append(
            f'<figure><img src="{html.escape(f["file"])}" alt="{html.escape(f["caption"])}">'
            f"<figcaption>{html.escape(f['caption'])} ({view})<br><small>{html.escape(figures)}</small>"
            "</figcaption></figure>"
        )
    body = "\n".join(rows)
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>conformap gallery</title>"
        "<style>body{font-family:sans-serif;max-width:1400px;margin:auto}img{max-width:100%;border:1px solid #ccc}"
        "figure{margin:2em 0}</style></head><body>\n"
        "<h1>conformap gallery: the experiments of Angenent, Haker, Tannenbaum and Kikinis (2000)</h1>\n"
        f"<p>Generated by <code>conformap gallery</code> in {seconds:.1f} s. Distortion figures are those of the "
        "map in the first panel.</p>\n"
        f"{body}\n</body></html>\n"
    )


def run(args: argparse.Namespace) -> int:
    image_size("--size", args.size)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise MeshWriteError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    progress = Progress.from_args(args)
    t0 = time.perf_counter()
    figs = _figures(tuple(args.size), progress)
    for f in figs:
        f["writer"](out / f["file"], f["img"])
        write_bytes(out / _view_file(f["file"]), f["view"], what="HTML")
        print(f"wrote {out / f['file']} and {out / _view_file(f['file'])}")
    write_bytes(out / "index.html", _index_html(figs, time.perf_counter() - t0).encode(), what="HTML")
    print(f"wrote {out / 'index.html'}")
    return 0
