"""Report whether a mesh can be mapped (a closed genus-0 triangle surface, or a disk: one boundary loop),
with its topology.

Exit status: 0 for a valid mesh, 1 for an invalid one, 2 for a file that cannot be read.
"""

from __future__ import annotations

import argparse

from conformap._exceptions import MeshError, NotClosedError
from conformap.cli._options import add_scene_mesh_arg, read_input
from conformap.io import READABLE
from conformap.io.files import json_text
from conformap.mesh.checks import validate
from conformap.mesh.problems import MeshReport, Problem

HELP = "check a mesh's validity and topology (closed or disk-like)"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    notes: list[str] = []
    try:
        mf = read_input(args)  # MeshReadError propagates: exit 2
    except MeshError as exc:  # readable, but not a triangle mesh: invalid, exit 1
        rep = MeshReport(problems=[Problem(type(exc), str(exc), 1)])
    else:
        rep = validate(mf.V, mf.F)
        if rep.n_boundary_loops == 1 and rep.problems and rep.problems[0].error is NotClosedError:
            disk = validate(mf.V, mf.F, target="disk")  # (one loop: a disk map is possible)
            rep = disk if disk.valid else rep
        notes = mf.notes
    if args.json:
        target = None if not rep.valid else ("disk" if rep.n_boundary_loops else "sphere")
        print(json_text(dict(rep.to_dict(), input=str(args.input), target=target, notes=notes)))
    else:
        print(f"input:           {args.input}")
        print(rep.format())
        for n in notes:
            print(f"note:            {n}")
    return 0 if rep.valid else 1
