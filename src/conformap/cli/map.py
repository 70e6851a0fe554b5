"""Map a closed genus-0 triangle mesh onto the unit sphere and report the map's distortion."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from .._exceptions import MeshWriteError
from ..io import FORMATS, WRITE_FORMATS, check_writable, output_format, write_mesh
from ..neuro import SPHERE_RADIUS
from ..prepare import Piece
from ..sphere import SphereMap
from ._options import (
    add_map_options,
    add_scene_mesh_arg,
    add_surface_options,
    prepared_pieces,
    read_input,
    sphere_or_disk,
)
from ._report import Progress, add_progress_args, map_report, print_map_report, print_map_reports

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "map a mesh to the sphere (closed) or the disk (one boundary loop)"
NEURO = ("freesurfer", "gifti")


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh ({', '.join(FORMATS)}, .gii, or a FreeSurfer surface such as lh.white)")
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
        default="freesurfer",
        help="format of those overlays (default freesurfer morphometry, as lh.curv)",
    )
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
    mf = read_input(args)
    parts = prepared_pieces(args, mf)
    reports = []
    for piece in parts:
        out = part_path(args.output, piece, len(parts))
        m = sphere_or_disk(args, piece.V, piece.F, progress)
        progress("measure distortion")
        rep = map_report(m, [*mf.notes, *piece.notes])
        if piece.label:
            rep["piece"] = piece.to_dict()
        if out:
            progress("write")
            rep.update(write_map(out, m, mf, piece, fmt, args))
        if args.write_distortion and isinstance(m, SphereMap):
            progress("write distortion")
            structure = args.structure or mf.meta.get("structure")  # the sphere's side, as written
            prefix = args.write_distortion if len(parts) == 1 else f"{args.write_distortion}.part{piece.number}"
            overlays = write_distortion(prefix, args.overlay_format, structure, m)
            rep["distortion_overlays"] = overlays
            rep["output"] = [*_listed(rep.get("output")), *(o["path"] for o in overlays.values())]
        reports.append(rep)
    progress.finish()
    if len(reports) == 1:
        print_map_report(reports[0], args.json)
    else:
        print_map_reports(reports, args.json)
    return 0


def _listed(output) -> list:
    return [] if output is None else [output] if isinstance(output, str) else list(output)


def part_path(output: str | None, piece: Piece, count: int) -> str | None:
    """Where a piece's map goes: the output itself for one piece, ``NAME.partK.EXT`` for each of several."""
    if output is None or count == 1:
        return output
    p = Path(output)
    return str(p.with_suffix("")) + f".part{piece.number}" + p.suffix


def write_map(out: str, m, mf, piece: Piece, fmt: str | None, args: argparse.Namespace) -> dict:
    """Write a piece's map in the input's vertex order (and its index map when it is not the whole input)."""
    k = piece.n_input_vertices
    meta = dict(mf.meta, structure=args.structure or mf.meta.get("structure"))
    if isinstance(m, SphereMap):
        radius = args.radius if args.radius is not None else (SPHERE_RADIUS if fmt in NEURO else 1.0)
        P, data = radius * m.S[:k], {"lon": m.lon[:k], "lat": m.lat[:k]}
    else:
        radius = args.radius if args.radius is not None else 1.0
        P, data = radius * m.P[:k], {"u": m.uv[:k, 0], "v": m.uv[:k, 1]}
        meta["geometric_type"] = "Flat"
    whole = piece.is_whole(len(mf.V))
    write_mesh(out, P, mf.F if whole else piece.F_output, point_data=data, format=fmt, meta=meta)
    written = {"output": str(out), "output_format": fmt, "radius": radius}
    if not whole:
        from ..export import write_vertex_map

        written["output"] = [str(out), str(write_vertex_map(out, piece.vertices))]
    return written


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
