"""Map a mesh to the sphere and write it textured: binary glTF, OBJ + MTL + PNG, or PLY with uv.

Longitude and latitude become the texture coordinates; vertices are split along the
date line and at the poles, and ``OUT.vertex_map.txt`` gives the input vertex of every
output vertex.
"""

from __future__ import annotations

import argparse

from conformap.cli._options import (
    add_scene_mesh_arg,
    add_surface_options,
    job_from_args,
)
from conformap.cli._report import Progress, add_progress_args, print_map_report
from conformap.cli._texture import add_image_args, add_upright_map_args
from conformap.io import READABLE
from conformap.job import TextureJob, run_texture
from conformap.texture.export import TEXTURED_FORMATS

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "write a textured mesh (.glb, .obj, .ply)"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument("-o", "--output", required=True, help=f"output ({', '.join(TEXTURED_FORMATS)})")
    add_image_args(p, layout=True)
    add_upright_map_args(p)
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
    progress = Progress.from_args(args)
    rep = run_texture(job_from_args(TextureJob, args), progress)
    progress.finish()
    print_map_report(rep, args.json, args.quiet)
    return 0
