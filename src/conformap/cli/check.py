"""Report whether a mesh is a closed genus-0 triangle surface, with its topology.

Exit status: 0 for a valid mesh, 1 for an invalid one, 2 for a file that cannot be read.
"""

from __future__ import annotations

import argparse
import json

from .._exceptions import MeshError
from ..checks import MeshReport, Problem, validate
from ..io import FORMATS, read_mesh

HELP = "check a mesh's validity and topology"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh ({', '.join(FORMATS)})")
    p.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    notes: list[str] = []
    try:
        mf = read_mesh(args.input)  # MeshReadError propagates: exit 2
    except MeshError as exc:  # readable, but not a triangle mesh: invalid, exit 1
        rep = MeshReport(problems=[Problem(type(exc), str(exc), 1)])
    else:
        rep = validate(mf.V, mf.F)
        notes = mf.notes
    if args.json:
        print(json.dumps(dict(rep.to_dict(), input=str(args.input), notes=notes), indent=2))
    else:
        print(f"input:           {args.input}")
        print(rep.format())
        for n in notes:
            print(f"note:            {n}")
    return 0 if rep.valid else 1
