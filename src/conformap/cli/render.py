"""Render a mesh offscreen to PNG: textured through its sphere map, or coloured by a per-vertex scalar.

Views are names (front, side, back, top, bottom) or AZIMUTH,ELEVATION in degrees,
drawn side by side; ``--inside`` cuts away the half facing the camera.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from conformap._ranges import image_size
from conformap.cli._options import (
    add_scene_mesh_arg,
    add_surface_options,
    job_from_args,
)
from conformap.cli._report import Progress, add_progress_args, print_map_report
from conformap.cli._texture import add_image_args, add_upright_map_args
from conformap.io import READABLE
from conformap.io.files import json_text
from conformap.job import (
    TextureJob,
    check_output_path,
    choose_image,
    load_scalars,
    map_report,
    pole_map,
    read_surface,
    resolved_up,
    textured,
)
from conformap.maps.disk import DiskMap
from conformap.render import VIEWS, colour_range, render_surface, up_axis
from conformap.texture import load_image

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "render a textured or coloured mesh to PNG"


def parse_view(text: str):
    if text in VIEWS:
        return text
    try:
        az, el = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"view {text!r}: use {', '.join(VIEWS)} or AZIMUTH,ELEVATION") from None
    if not (math.isfinite(az) and -90.0 <= el <= 90.0):
        raise argparse.ArgumentTypeError(f"view {text!r}: the azimuth a finite number, the elevation from -90 to 90")
    return (az, el)


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument("-o", "--output", required=True, help="output PNG")
    add_image_args(p, scalar=True)
    add_upright_map_args(p)
    add_surface_options(p, pieces=False)
    p.add_argument("--view", type=parse_view, nargs="+", default=["front"], help="views (default: front)")
    p.add_argument(
        "--inside", action="store_true", help="cut away the near half to show the inside (its section see-through grey)"
    )
    p.add_argument("--size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"), help="pixels per view")
    p.add_argument(
        "--map",
        action="store_true",
        help="map and texture the surface even where the file (glTF) holds a texture of its own, which is "
        "shown otherwise",
    )
    p.add_argument("--json", action="store_true", help="print the report (the map's, when it maps) as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    image_size("--size", args.size)
    check_output_path(args.output, [args.input, args.image, args.scalar], (".png",))
    job = job_from_args(TextureJob, args)
    progress = Progress.from_args(args)
    progress("read")
    own = _own_texture(args)
    if own is None:
        mf = read_surface(job)
        up, up_why = resolved_up(job, mf)
    else:  # (the file's own textured mesh is all a render of it needs: no second reading)
        up, up_why = up_axis(job.up or "auto", "gltf")
    if args.scalar:
        rep = _render_scalars(args, mf, up, progress)
    elif own is not None:
        rep = _render_own_texture(args, own, up, progress)
    else:
        rep = _render_texture(args, job, mf, up, progress)
    progress.finish()
    rep.update(up=up, up_reason=up_why, output=[str(args.output)])
    if not args.scalar and own is None:
        print_map_report(rep, args.json, args.quiet)
    elif args.json:
        print(json_text(rep))
    elif not args.quiet:
        shown = (
            f"coloured by:       {rep['scalar']} (from {rep['range'][0]:.4g} to {rep['range'][1]:.4g})"
            if args.scalar
            else "texture:           the file's own (--map maps the surface and textures it anew)"
        )
        lines = [f"vertices:          {rep['vertices']}", f"faces:             {rep['faces']}", shown]
        lines += [f"views:             {', '.join(rep['views'])}", f"up axis:           {up} ({up_why})"]
        print("\n".join([*lines, f"wrote:             {args.output}"]))
    return 0


def _own_texture(args: argparse.Namespace):
    """The input's own texture, ``(V, F, UV, image)``, where it is a textured glTF and no other texture
    or map was asked for; else None."""
    from conformap.io import gltf_texture

    asked = args.map or args.scalar or args.image or args.grid or args.checker
    return None if asked else gltf_texture(args.input, args.scene_mesh)


def _render_own_texture(args: argparse.Namespace, own, up: str, progress) -> dict:
    """The file's own textured mesh, rendered as stored; its report."""
    V, F, UV, image = own
    progress("rendering")
    render_surface(
        V, F, uv=UV, image=image, views=args.view, size=tuple(args.size), inside=args.inside, path=args.output, up=up
    )
    return {"vertices": int(len(V)), "faces": int(len(F)), "texture": "own", "views": [str(v) for v in args.view]}


def _render_scalars(args: argparse.Namespace, mf, up: str, progress) -> dict:
    """The surface coloured by ``--scalar``'s values, rendered; its report."""
    values = load_scalars(args.scalar, len(mf.V))
    progress("rendering")
    clim, cmap = colour_range(values)  # (2nd-98th percentiles: a few outliers do not wash the colours out)
    render_surface(
        mf.V,
        mf.F,
        scalars=values,
        scalar_name=Path(args.scalar).stem,
        views=args.view,
        clim=clim,
        cmap=cmap,
        size=tuple(args.size),
        inside=args.inside,
        path=args.output,
        up=up,
    )
    return {
        "vertices": int(len(mf.V)),
        "faces": int(len(mf.F)),
        "scalar": str(args.scalar),
        "range": [float(values.min()), float(values.max())],
        "views": [str(v) for v in args.view],
    }


def _render_texture(args: argparse.Namespace, job: TextureJob, mf, up: str, progress) -> dict:
    """The surface mapped and textured as ``texture`` does, rendered; the map's report."""
    image = load_image(args.image) if args.image else None  # (an unreadable image fails before the map)
    m = pole_map(job, mf.V, mf.F, progress, up)
    img, name = choose_image(job, square=isinstance(m, DiskMap), loaded=image)
    progress("texture coordinates")
    t, trep = textured(mf.V, mf.F, m, job)
    progress("rendering")
    render_surface(
        t.V,
        t.F,
        uv=t.UV,
        image=img,
        views=args.view,
        size=tuple(args.size),
        inside=args.inside,
        path=args.output,
        up=up,
    )
    return map_report(m, mf.notes) | {"texture": name, **trep}
