"""Write a viewer of a mesh and its map: one HTML file that opens from disk with no network, where a
slider morphs the surface into its sphere (and, with --flat, its flat map), coloured by the texture,
the curvature, the map's distortion or an overlay, a click naming the vertex under the cursor."""

from __future__ import annotations

import argparse

from conformap.cli._options import (
    add_scene_mesh_arg,
    add_surface_options,
    job_from_args,
)
from conformap.cli._report import Progress, add_progress_args
from conformap.cli._texture import add_image_args, add_upright_map_args
from conformap.io import READABLE
from conformap.io.files import json_text
from conformap.job.view import ViewJob, run_view

HELP = "write one HTML file that morphs the surface into its sphere and flat map (opens offline)"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument("-o", "--output", required=True, help="the page (.html)")
    p.add_argument(
        "--sphere",
        metavar="FILE",
        help="the surface's sphere map, read instead of made: a mesh of the same faces (e.g. FreeSurfer's lh.sphere)",
    )
    p.add_argument("--flat", action="store_true", help="the slider goes on to the flat latitude/longitude map")
    p.add_argument(
        "--overlay",
        nargs="+",
        default=(),
        metavar="FILE",
        help="per-vertex values to colour by, each with a colour bar (FreeSurfer morphometry, .mgh, .gii, .npy, .txt)",
    )
    p.add_argument("--title", help="the page's title (default: the input's file name)")
    add_image_args(p)
    add_upright_map_args(p)
    add_surface_options(p, pieces=False)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    progress = Progress.from_args(args)
    args.overlay = tuple(args.overlay)
    rep = run_view(job_from_args(ViewJob, args), progress)
    progress.finish()
    if args.json:
        print(json_text(rep))
    elif not args.quiet:
        for line in rep.get("summary", []):
            print(f"map:               {line}")
        print(f"wrote:             {rep['output'][0]} ({rep['viewer_bytes'] / 1e6:.1f} MB)")
        for note in rep["notes"]:
            print(f"note:              {note}")
    return 0
