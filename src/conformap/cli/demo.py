"""Map a built-in surface (a bumpy sphere like the paper's Figure 1), texture it and render it.

Without ``-o`` it maps and reports (numpy and scipy only). With ``-o DIR`` it also
writes ``DIR/demo.glb`` (the textured surface, image embedded), ``DIR/demo.png``
(rendered offscreen from three views), ``DIR/demo_sphere.ply`` (the sphere map,
same vertex order) and ``DIR/view.html`` (a viewer that morphs the surface into its
sphere and flat map, opened in any browser), which needs the ``all`` extra.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from conformap import gallery
from conformap._exceptions import MeshWriteError
from conformap._ranges import in_range
from conformap.cli._report import Progress, add_progress_args, print_map_report
from conformap.io import write_mesh
from conformap.job import map_report
from conformap.maps.sphere import sphere_map

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "map, texture and render a built-in surface"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--subdivisions", type=int, default=4, help="icosphere level of the surface (4: 2,562 vertices)")
    p.add_argument(
        "-o", "--output", metavar="DIR", help="write demo.glb, demo.png, demo_sphere.ply and view.html into DIR"
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


#: The largest --subdivisions: icosphere(8) has 655,362 vertices (a minute's map); each level is four times more.
MAX_SUBDIVISIONS = 8


def run(args: argparse.Namespace) -> int:
    in_range("--subdivisions", args.subdivisions, 0, MAX_SUBDIVISIONS, integer=True)
    progress = Progress.from_args(args)
    V, F = gallery.bumpy_sphere(args.subdivisions)
    notes = [f"built-in surface: gallery.bumpy_sphere({args.subdivisions})"]
    if not args.output:
        rep = map_report(sphere_map(V, F), notes)
        print_map_report(rep, args.json, args.quiet)
        return 0
    from conformap.io.outputs import write_all
    from conformap.job import PHOTO, texture_report, upright_poles
    from conformap.render import render_surface
    from conformap.texture import photo_texture, texture_coordinates
    from conformap.texture.export import export_textured
    from conformap.view import report_lines, viewer_page

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise MeshWriteError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    poles = upright_poles(V, "z")  # (the photograph upright, its middle to the front)
    progress(f"mapping (north pole at the top vertex, {poles['north']})")
    m = sphere_map(V, F, **poles)
    t = texture_coordinates(V, F, m.S)
    img = photo_texture()
    progress("writing demo.glb")
    files = export_textured(out / "demo.glb", t, img, up="z")
    files.append(write_mesh(out / "demo_sphere.ply", m.S, F, point_data={"lon": m.lon, "lat": m.lat}))
    progress("rendering demo.png")
    render_surface(
        t.V,
        t.F,
        uv=t.UV,
        image=img,
        views=["front", (120, 20), (240, -20)],
        size=(480, 420),
        title="conformap demo: a photograph on a bumpy sphere",
        path=out / "demo.png",
    )
    files.append(out / "demo.png")
    rep = map_report(m, notes)
    progress("writing view.html")
    page = viewer_page(
        V, F, m.S, uv=t, image=img, texture_name=PHOTO, flat=True, title="conformap demo", summary=report_lines(rep)
    )
    files += write_all([(out / "view.html", page.encode("utf-8"), "HTML")])
    rep.update(texture=PHOTO, **texture_report(t), output=[str(f) for f in files])
    print_map_report(rep, args.json, args.quiet)
    return 0
