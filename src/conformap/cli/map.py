"""Map a closed genus-0 triangle mesh onto the unit sphere and report the map's distortion."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .._exceptions import MeshWriteError
from ..io import FORMATS, format_of, read_mesh, write_mesh
from ..sphere import SphereMapper
from ._options import add_map_options, map_options
from ._report import Progress, add_progress_args, map_report, print_map_report

HELP = "map a mesh to the sphere"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh ({', '.join(FORMATS)})")
    p.add_argument("-o", "--output", help="write the sphere mesh here, same vertex order; format from the suffix")
    add_map_options(p, aliases=True)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def check_output(output: str | None, input_path: str) -> None:
    """Fail before any work if the output can't be written or would overwrite the input."""
    check_output_path(output, input_path, None)


def check_output_path(output: str | None, input_path: str, suffixes: tuple[str, ...] | None) -> None:
    """Check an output path: known suffix (mesh formats, or one of ``suffixes``), not the input, folder exists."""
    if output is None:
        return
    out = Path(output)
    if suffixes is None:
        try:
            format_of(output)
        except Exception as exc:
            raise MeshWriteError(str(exc)) from None
    elif out.suffix.lower() not in suffixes:
        raise MeshWriteError(f"{output}: unknown output format {out.suffix or '(none)'}; use {', '.join(suffixes)}")
    if out.exists() and Path(input_path).exists() and os.path.samefile(out, input_path):
        raise MeshWriteError(f"{output}: refusing to overwrite the input mesh; choose another output name")
    if not (out.parent if str(out.parent) else Path(".")).is_dir():
        raise MeshWriteError(f"{output}: folder {out.parent} does not exist")


def run(args: argparse.Namespace) -> int:
    check_output(args.output, args.input)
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
        write_mesh(args.output, m.S, mf.F, point_data={"lon": m.lon, "lat": m.lat})
        rep["output"] = str(args.output)
    progress.finish()
    print_map_report(rep, args.json)
    return 0
