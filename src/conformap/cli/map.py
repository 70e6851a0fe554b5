"""Map a closed genus-0 triangle mesh onto the unit sphere and report the map's distortion."""

from __future__ import annotations

import argparse

from conformap.cli._options import (
    add_density_option,
    add_map_options,
    add_scene_mesh_arg,
    add_surface_options,
    job_from_args,
)
from conformap.cli._report import Progress, add_progress_args, print_map_report, print_map_reports
from conformap.io import READABLE, WRITE_FORMATS
from conformap.job import OVERLAY_SUFFIXES, MapJob, run_map

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "map a mesh to the sphere (closed) or the disk (one boundary loop)"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument(
        "-o",
        "--output",
        help="write the sphere mesh here, same vertex order; format from the name (lh.sphere: "
        "FreeSurfer, .gii: GIFTI, .obj .ply .off .stl)",
    )
    p.add_argument("--format", choices=WRITE_FORMATS, help="write this format whatever the output's name")
    p.add_argument(
        "--radius",
        type=float,
        metavar="R",
        help="radius of the written sphere (default 100 for FreeSurfer and "
        "GIFTI, as FreeSurfer's spheres; 1 otherwise)",
    )
    p.add_argument(
        "--structure",
        choices=("CortexLeft", "CortexRight"),
        help="GIFTI AnatomicalStructurePrimary (default: the input's, or from an lh./rh. name)",
    )
    add_map_options(p, aliases=True)
    add_density_option(p)
    add_surface_options(p)
    p.add_argument(
        "--write-distortion",
        metavar="PREFIX",
        help="also write per-vertex overlays PREFIX.areal (log2 area "
        "ratio), PREFIX.angle (mean corner error, degrees) and PREFIX.curv (mean curvature of the input)",
    )
    p.add_argument(
        "--overlay-format",
        choices=OVERLAY_SUFFIXES,
        help="format of those overlays (default freesurfer morphometry, as lh.curv)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    progress = Progress.from_args(args)
    reports = run_map(job_from_args(MapJob, args), progress)
    progress.finish()
    if len(reports) == 1:
        print_map_report(reports[0], args.json, args.quiet)
    else:
        print_map_reports(reports, args.json, args.quiet)
    return 0
