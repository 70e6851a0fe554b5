"""Map a built-in surface (a bumpy sphere like the paper's Figure 1) and report the map."""

from __future__ import annotations

import argparse

from .. import gallery
from ..io import write_mesh
from ..sphere import sphere_map
from ._report import map_report, print_map_report

HELP = "map a built-in surface and report"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--subdivisions", type=int, default=5, help="icosphere level of the surface (5: 10,242 vertices)")
    p.add_argument("-o", "--output", help="also write the surface's sphere map here (.obj, .ply, .off, .stl)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    V, F = gallery.bumpy_sphere(args.subdivisions)
    m = sphere_map(V, F)
    rep = map_report(m, [f"built-in surface: gallery.bumpy_sphere({args.subdivisions})"])
    if args.output:
        write_mesh(args.output, m.S, F, point_data={"lon": m.lon, "lat": m.lat})
        rep["output"] = str(args.output)
    print_map_report(rep, args.json)
    return 0
