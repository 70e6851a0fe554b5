"""Map a mesh and bake layers on its texture grid (the paper's 5.2): lighting into the base colour
of a textured mesh, and the object-space normal map, curvature and overlays as images beside it."""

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
from conformap.job import BakeJob, run_bake
from conformap.job.bake import LAYERS
from conformap.texture.export import TEXTURED_FORMATS

REPORTS_A_MAP = True
HELP = "bake lighting, normals, curvature and overlays on the texture grid (.glb, .obj, .ply + images)"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument(
        "-o",
        "--output",
        required=True,
        help=f"the textured mesh ({', '.join(TEXTURED_FORMATS)}), its base colour the lighting bake; the other "
        "layers beside it as OUT.LAYER.png (and OUT.LAYER.16.png, 16-bit data, for curvature and overlays)",
    )
    p.add_argument(
        "--layer",
        dest="layers",
        nargs="+",
        choices=LAYERS,
        default=None,
        help="what to bake (default: lighting normal): lighting (diffuse, into the base colour), normal "
        "(object space), tangent (tangent space, MikkTSpace's frames: glTF binds it as the normal texture), "
        "occlusion (ambient, by ray casting: the bake extra; glTF binds it), curvature (mean "
        "curvature)",
    )
    p.add_argument(
        "--overlay",
        nargs="+",
        default=(),
        metavar="FILE",
        help="per-vertex files baked as layers named by their file names (FreeSurfer morphometry, .mgh, .gii, "
        ".npy, .txt)",
    )
    p.add_argument("--size", type=int, nargs=2, default=(1024, 1024), metavar=("W", "H"), help="texels of the images")
    p.add_argument("--margin", type=int, default=16, metavar="PX", help="texels dilated across the seams (16)")
    p.add_argument("--samples", type=int, default=64, metavar="N", help="rays a texel for occlusion (64)")
    p.add_argument(
        "--from",
        dest="source",
        metavar="FINE",
        help="a finer mesh of the same shape: its normals, lighting and occlusion baked onto this one's texture "
        "(each texel carried along its normal to the finer surface; the bake extra)",
    )
    p.add_argument(
        "--cage",
        type=float,
        default=0.02,
        metavar="D",
        help="with --from: how far outside the mesh the ray towards the finer one starts, a share of the "
        "bounding box's diagonal (0.02; it looks twice as far)",
    )
    p.add_argument("--plain", action="store_true", help="light a white surface, not the texture")
    p.add_argument("--mask", action="store_true", help="also write OUT.mask.png: the texels a triangle covers, white")
    add_image_args(p, layout=True)
    add_upright_map_args(p)
    add_surface_options(p, pieces=False)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    progress = Progress.from_args(args)
    if args.layers is None:
        args.layers = ["lighting", "normal"] if not args.overlay else []
    args.layers, args.overlay, args.size = tuple(args.layers), tuple(args.overlay), tuple(args.size)
    rep = run_bake(job_from_args(BakeJob, args), progress)
    progress.finish()
    print_map_report(rep, args.json, args.quiet)
    return 0
