"""Map a mesh to the sphere and write it textured: binary glTF, OBJ + MTL + PNG, or PLY with uv.

Longitude and latitude become the texture coordinates; vertices are split along the
date line and at the poles, and ``OUT.vertex_map.txt`` gives the input vertex of every
output vertex.
"""

from __future__ import annotations

import argparse

from .._exceptions import MeshWriteError
from ..disk import DiskMap
from ..export import TEXTURED_FORMATS, export_textured, uv_into_obj
from ..texture import load_image
from ._options import add_map_options, add_scene_mesh_arg, add_surface_options, read_input
from ._report import Progress, add_progress_args, map_report, print_map_report
from ._texture import add_image_args, add_up_arg, choose_image, pole_map, resolved_up, textured
from .map import check_output_path

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "write a textured mesh (.glb, .obj, .ply)"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="input mesh")
    add_scene_mesh_arg(p)
    p.add_argument("-o", "--output", required=True, help=f"output ({', '.join(TEXTURED_FORMATS)})")
    add_image_args(p)
    add_map_options(p, north_default="the highest vertex (along --up)", aliases=True)
    add_up_arg(p)
    p.add_argument(
        "--keep-attributes",
        action="store_true",
        help="OBJ in and out: write a copy of the input with the texture coordinates in it and everything else "
        "kept (normals, groups, comments; vertex order), instead of a new mesh",
    )
    add_surface_options(p, pieces=False)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    check_output_path(args.output, args.input, TEXTURED_FORMATS)
    if args.keep_attributes and not (args.input.lower().endswith(".obj") and args.output.lower().endswith(".obj")):
        raise MeshWriteError("--keep-attributes writes into a copy of an OBJ input: give an .obj input and output")
    progress = Progress.from_args(args)
    progress("read")
    mf = read_input(args)
    image = load_image(args.image) if args.image else None  # (an unreadable image fails before the map)
    up, up_why = resolved_up(args, mf)
    m = pole_map(mf.V, mf.F, args, progress, up)
    img, name = choose_image(args, square=isinstance(m, DiskMap), loaded=image)
    progress("texture coordinates")
    t, trep = textured(mf.V, mf.F, m, args)
    progress("write")
    keep = [p for p in (args.input, getattr(args, "image", None)) if p]
    if args.keep_attributes:
        files = uv_into_obj(args.input, args.output, t, img, keep=keep)
    else:
        files = export_textured(args.output, t, img, keep=keep)
    rep = map_report(m, mf.notes)
    rep.update(texture=name, **trep, output=[str(f) for f in files], up=up, up_reason=up_why)
    progress.finish()
    print_map_report(rep, args.json)
    return 0
