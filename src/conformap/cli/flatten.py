"""Flatten a surface through its conformal sphere: an image of the surface, its sphere and its flat map,
coloured alike by mean curvature or any per-vertex overlay, with one colour bar; optionally the flat map
as a mesh (z = 0) for other tools.

The flat map is a projection of the sphere (latlong: longitude and latitude; mollweide: equal-area;
stereographic: conformal, the north hemisphere inside the unit circle). The sphere is oriented like the
surface (a brain's superior side at the north); ``--turn-north V`` turns vertex V to the flat map's
north instead (the map itself unchanged; ``--north V`` puts V at the map's own north pole).
"""

from __future__ import annotations

import argparse

from conformap.cli._options import add_density_option, add_map_options, add_scene_mesh_arg, job_from_args
from conformap.cli._report import Progress, add_progress_args, print_map_report
from conformap.cli._texture import add_up_arg
from conformap.io import FORMATS, READABLE
from conformap.job import FlattenJob, run_flatten
from conformap.texture.flatten import PROJECTIONS

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "flatten a surface through its sphere: a three-panel image and a flat mesh"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument("-o", "--output", required=True, help="output PNG")
    p.add_argument(
        "--overlay",
        metavar="FILE",
        help="colour by these per-vertex values (FreeSurfer morphometry such as lh.curv or lh.thickness, "
        ".mgh/.mgz, GIFTI shape, .npy, text); default: the input's mean curvature",
    )
    p.add_argument("--name", help="the values' name for the colour bar (default: the overlay's file name)")
    p.add_argument("--units", default=None, help="the values' units for the colour bar, e.g. mm")
    p.add_argument("--projection", choices=PROJECTIONS, default="latlong", help="flat map projection (default latlong)")
    p.add_argument(
        "--turn-north",
        type=int,
        metavar="V",
        help="turn the sphere so vertex V is the flat map's north (top or centre), the map itself unchanged",
    )
    add_up_arg(p, "for the views and the flat map's north")
    p.add_argument(
        "--mesh",
        metavar="FILE",
        help=f"also write the flat map as a mesh with z = 0 ({', '.join(FORMATS)}); latlong and mollweide split it "
        "along the date line and write FILE.vertex_map.txt",
    )
    p.add_argument("--size", type=int, nargs=2, default=(480, 420), metavar=("W", "H"), help="pixels per 3D panel")
    add_map_options(p)
    add_density_option(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    progress = Progress.from_args(args)
    rep = run_flatten(job_from_args(FlattenJob, args), progress)
    progress.finish()
    print_map_report(rep, args.json, args.quiet)
    return 0
