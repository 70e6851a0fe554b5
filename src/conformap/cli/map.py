"""Map a closed genus-0 triangle mesh onto the unit sphere and report the map's distortion."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from .._exceptions import MeshWriteError
from ..io import FORMATS, WRITE_FORMATS, check_writable, output_format, read_mesh, write_mesh
from ..neuro import SPHERE_RADIUS
from ..sphere import SphereMapper
from ._options import add_map_options, map_options
from ._report import Progress, add_progress_args, map_report, print_map_report

HELP = "map a mesh to the sphere"
NEURO = ("freesurfer", "gifti")


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh ({', '.join(FORMATS)}, .gii, or a FreeSurfer surface such as lh.white)")
    p.add_argument(
        "-o", "--output", help="write the sphere mesh here, same vertex order; format from the name (lh.sphere: "
        "FreeSurfer, .gii: GIFTI, .obj .ply .off .stl)",
    )  # fmt: skip
    p.add_argument("--format", choices=WRITE_FORMATS, help="write this format whatever the output's name")
    p.add_argument(
        "--radius", type=float, metavar="R", help="radius of the written sphere (default 100 for FreeSurfer and "
        "GIFTI, as FreeSurfer's spheres; 1 otherwise)",
    )  # fmt: skip
    p.add_argument(
        "--structure", choices=("CortexLeft", "CortexRight"),
        help="GIFTI AnatomicalStructurePrimary (default: the input's, or from an lh./rh. name)",
    )  # fmt: skip
    add_map_options(p, aliases=True)
    p.add_argument(
        "--write-distortion", metavar="PREFIX", help="also write per-vertex overlays PREFIX.areal (log2 area "
        "ratio), PREFIX.angle (mean corner error, degrees) and PREFIX.curv (mean curvature of the input)",
    )  # fmt: skip
    p.add_argument(
        "--overlay-format", choices=OVERLAY_SUFFIXES, default="freesurfer",
        help="format of those overlays (default freesurfer morphometry, as lh.curv)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def check_output(output: str | None, input_path: str, forced: str | None = None) -> str | None:
    """Fail before any work if the output can't be written or would overwrite the input; its format."""
    fmt = None if output is None else output_format(output, forced)
    check_output_path(output, input_path, ())
    return fmt


def check_output_path(output: str | None, input_path: str, suffixes: tuple[str, ...] | None) -> None:
    """Check an output path: one of ``suffixes`` (if any), not the input, its folder exists."""
    if output is None:
        return
    out = Path(output)
    if suffixes and out.suffix.lower() not in suffixes:
        raise MeshWriteError(f"{output}: unknown output format {out.suffix or '(none)'}; use {', '.join(suffixes)}")
    if out.exists() and Path(input_path).exists() and os.path.samefile(out, input_path):
        raise MeshWriteError(f"{output}: refusing to overwrite the input mesh; choose another output name")
    check_writable(out)


def run(args: argparse.Namespace) -> int:
    fmt = check_output(args.output, args.input, args.format)
    progress = Progress.from_args(args)
    progress("read")
    mf = read_mesh(args.input)
    opts = map_options(args)
    mapper = SphereMapper(mf.V, mf.F, solver=opts.solver, progress=progress)
    m = mapper.map(options=opts, progress=progress)
    progress("measure distortion")
    rep = map_report(m, mf.notes)
    if args.output:
        progress("write")
        radius = args.radius if args.radius is not None else (SPHERE_RADIUS if fmt in NEURO else 1.0)
        meta = dict(mf.meta, structure=args.structure or mf.meta.get("structure"))
        write_mesh(args.output, radius * m.S, mf.F, point_data={"lon": m.lon, "lat": m.lat}, format=fmt, meta=meta)
        rep["output"] = str(args.output)
        rep["output_format"], rep["radius"] = fmt, radius
    if args.write_distortion:
        progress("write distortion")
        structure = args.structure or mf.meta.get("structure")  # the sphere's side, as written
        overlays = write_distortion(args.write_distortion, args.overlay_format, structure, m)
        rep["distortion_overlays"] = overlays
        rep["output"] = [*([rep["output"]] if "output" in rep else []), *(o["path"] for o in overlays.values())]
    progress.finish()
    print_map_report(rep, args.json)
    return 0


#: ``--overlay-format``: the suffix each overlay file gets (FreeSurfer morphometry has none).
OVERLAY_SUFFIXES = {"freesurfer": "", "gifti": ".shape.gii", "mgh": ".mgh", "npy": ".npy", "txt": ".txt"}


def write_distortion(prefix: str, fmt: str, structure: str | None, m) -> dict:
    """The map's per-vertex distortion and the input's mean curvature as overlays; their paths and means."""
    from ..distortion import vertex_distortion
    from ..laplacian import mean_curvature
    from ..neuro import write_overlay

    overlays = {**vertex_distortion(m.V, m.S, m.F), "curv": mean_curvature(m.V, m.F)}
    out = {}
    for name, values in overlays.items():
        path = write_overlay(f"{prefix}.{name}{OVERLAY_SUFFIXES[fmt]}", values, structure=structure)
        out[name] = {"path": str(path), "mean": float(np.mean(values)), "mean_abs": float(np.mean(np.abs(values)))}
    return out
