"""Flatten a surface through its conformal sphere: an image of the surface, its sphere and its flat map,
coloured alike by mean curvature or any per-vertex overlay, with one colour bar; optionally the flat map
as a mesh (z = 0) for other tools.

The flat map is a projection of the sphere (latlong: longitude and latitude; mollweide: equal-area;
stereographic: conformal, the north hemisphere inside the unit circle). The sphere is oriented like the
surface (a brain's superior side at the north); ``--pole V`` turns vertex V to the north instead.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .._exceptions import OptionError
from ..export import write_vertex_map
from ..flatten import PROJECTIONS, flat_mesh, pole_rotation
from ..io import FORMATS, write_mesh
from ..laplacian import mean_curvature
from ..render import up_rotation
from ..sphere import SphereMapper
from ._options import add_map_options, add_scene_mesh_arg, map_options, read_input
from ._report import Progress, add_progress_args, map_report, print_map_report
from ._texture import add_up_arg, resolved_up
from .map import check_output_path
from .render import load_scalars

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "flatten a surface through its sphere: a three-panel image and a flat mesh"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="input mesh")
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
    p.add_argument("--pole", type=int, metavar="V", help="turn vertex V to the flat map's north (top or centre)")
    add_up_arg(p, "for the views and the flat map's north", default=("z", "brains' RAS coordinates put superior at +z"))
    p.add_argument(
        "--mesh",
        metavar="FILE",
        help=f"also write the flat map as a mesh with z = 0 ({', '.join(FORMATS)}); latlong and mollweide split it "
        "along the date line and write FILE.vertex_map.txt",
    )
    p.add_argument("--size", type=int, nargs=2, default=(480, 420), metavar=("W", "H"), help="pixels per 3D panel")
    add_map_options(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    check_output_path(args.output, args.input, (".png",))
    if args.mesh:
        check_output_path(args.mesh, args.input, tuple(FORMATS))
    progress = Progress.from_args(args)
    progress("read")
    mf = read_input(args)
    n = len(mf.V)
    if args.pole is not None and not 0 <= args.pole < n:
        raise OptionError(f"--pole {args.pole}: the mesh has vertices 0 to {n - 1}")
    if args.overlay:
        values = load_scalars(args.overlay, n)
        name = args.name or Path(args.overlay).name
    else:
        values = mean_curvature(mf.V, mf.F)
        name = args.name or "mean curvature H"
    label = f"{name} ({args.units})" if args.units else name
    opts = map_options(args)
    m = SphereMapper(mf.V, mf.F, solver=opts.solver, progress=progress).map(options=opts, progress=progress)
    up, why = resolved_up(args, mf)
    R = up_rotation(up)  # (the views and the flat map see the surface and its sphere turned up to +z alike)
    V, S = mf.V @ R.T, m.S @ R.T
    S = S if args.pole is None else S @ pole_rotation(S, args.pole).T
    rep = map_report(m, mf.notes)
    rep.update(up=up, up_reason=why)
    written = []
    if args.mesh:
        progress("flat mesh")
        fm = flat_mesh(mf.V, mf.F, S, args.projection)
        written.append(str(write_mesh(args.mesh, fm.V, fm.F)))
        if len(fm.V) != n:
            written.append(str(write_vertex_map(args.mesh, fm.vertex_map)))
        dropped = int(len(mf.F) - len(fm.F))
        rep["flat_mesh"] = {"vertices": int(len(fm.V)), "faces": int(len(fm.F)), "dropped_faces": dropped}
    progress("render")
    from ..render import flat_figure

    lateral = (-90.0, 0.0) if V[:, 0].mean() < 0 else (90.0, 0.0)  # a left hemisphere's outside faces -x
    flat_figure(
        V,
        mf.F,
        S,
        values,
        projection=args.projection,
        label=label,
        views=[lateral],
        size=tuple(args.size),
        title=Path(args.input).name,
        path=args.output,
    )
    written.insert(0, str(args.output))
    progress.finish()
    finite = values[np.isfinite(values)]
    rep.update(
        output=written,
        projection=args.projection,
        pole=args.pole,
        overlay=label,
        overlay_range=[float(finite.min()), float(finite.max())] if finite.size else None,
    )
    print_map_report(rep, args.json)
    return 0
