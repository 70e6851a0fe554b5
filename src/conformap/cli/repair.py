"""Repair a mesh: merge duplicate vertices, drop degenerate, duplicate and stray elements, orient
consistently, split pinched vertices; print what changed and write the index map.

The output keeps the input's vertices in their order (merged ones by their first), copies of
split vertices after them; OUTPUT.vertex_map.txt gives each output vertex's input index.
"""

from __future__ import annotations

import argparse

from conformap.cli._options import add_scene_mesh_arg, read_input
from conformap.cli._report import Progress, add_progress_args
from conformap.io import READABLE, WRITE_FORMATS, write_mesh
from conformap.io.files import json_text
from conformap.io.outputs import OutputSet
from conformap.job import checked_output
from conformap.mesh.checks import validate
from conformap.mesh.prepare import HANDLE_SIZE
from conformap.mesh.repair import MERGE_TOLERANCE, repair_mesh, require_faces
from conformap.texture.export import vertex_map_path, write_vertex_map

HELP = "repair a mesh (duplicates, degenerate faces, orientation, pinched vertices) and say what changed"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help=f"input mesh: {READABLE}")
    add_scene_mesh_arg(p)
    p.add_argument("-o", "--output", required=True, help="the repaired mesh; OUTPUT.vertex_map.txt beside it")
    p.add_argument("--format", choices=WRITE_FORMATS, help="write this format whatever the output's name")
    p.add_argument(
        "--tolerance",
        type=float,
        default=MERGE_TOLERANCE,
        metavar="T",
        help=f"merge vertices closer than T times the bounding box's diagonal (default {MERGE_TOLERANCE:g}; 0: only "
        "identical ones)",
    )
    p.add_argument("--largest", action="store_true", help="keep only the largest connected piece")
    p.add_argument(
        "--remove-handles",
        nargs="?",
        type=float,
        const=HANDLE_SIZE,
        default=None,
        metavar="SIZE",
        help="then cut tiny handles (loops around them at most SIZE times the bounding box's diagonal, default "
        f"{HANDLE_SIZE:g}) and cap both sides: the cut's copies and the caps' centres are added after the other "
        "vertices (index -1 in the index map for a centre)",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_progress_args(p)


def run(args: argparse.Namespace) -> int:
    from conformap._exceptions import GenusError, OptionError

    if not args.tolerance >= 0 or args.tolerance == float("inf"):
        raise OptionError(f"--tolerance must be a finite number >= 0, got {args.tolerance!r}")
    fmt = checked_output(args.output, args.input, args.format)
    outs = OutputSet([args.input])
    mesh_out = outs.plan(args.output, "the repaired mesh")
    vm = outs.plan(vertex_map_path(args.output), "its index map")
    progress = Progress.from_args(args)
    progress("read")
    mf = read_input(args)
    progress("repair")
    V, F, vertex_map, rep = repair_mesh(mf.V, mf.F, tolerance=args.tolerance, largest_only=args.largest)
    require_faces(F, rep)  # (nothing is written for a mesh the repair emptied)
    handles_said, handles_left = [], ""
    if args.remove_handles is not None:
        if not 0 < args.remove_handles < float("inf"):
            raise OptionError(f"--remove-handles SIZE must be a positive number, got {args.remove_handles!r}")
        progress("remove handles")
        V, F, vertex_map, handles_said, handles_left = _remove_handles(V, F, vertex_map, args.remove_handles)
    progress("check")
    after = validate(V, F)
    progress("write")
    with outs:
        write_mesh(outs.path(mesh_out), V, F, format=fmt, meta=mf.meta)
        write_vertex_map(outs.path(mesh_out), vertex_map)
        outs.commit()
    progress.finish()
    report = dict(
        rep.to_dict(),
        input=str(args.input),
        output=[str(args.output), str(vm)],
        handles=handles_said,
        valid=after.valid,
        problems=[p.to_dict() for p in after.problems],
        notes=list(mf.notes),
    )
    if args.json:
        print(json_text(report))
        return 0
    lines = [
        f"input:             {args.input} ({rep.vertices_in} vertices, {rep.faces_in} faces)",
        *(
            f"changed:           {line}"
            for line in rep.lines() + handles_said or ["nothing: no problem repair fixes was found"]
        ),
        f"output:            {len(V)} vertices, {len(F)} faces",
        f"wrote:             {args.output}",
        f"wrote:             {vm}",
    ]
    if after.valid:
        lines.append("now:               a closed genus-0 surface: conformap map maps it to the sphere")
    else:
        still = [handles_left if handles_left and p.error is GenusError else p.message for p in after.problems]
        lines += [f"still:             {line}" for line in still]
    lines += [f"note:              {n}" for n in mf.notes]
    print("\n".join(lines))
    return 0


def _remove_handles(V, F, vertex_map, size):
    """Cut tiny handles of a repaired closed surface; the index map grows with the copies (and -1 per centre)."""
    import numpy as np

    from conformap.mesh.prepare import cut_handles

    V2, F2, extra, cut, said, left = cut_handles(V, F, np.zeros(0, np.int64), size)
    if not cut:
        return V, F, vertex_map, said, left
    lookup = np.concatenate([vertex_map, [-1]])  # (extra -1: a centre stays -1)
    return V2, F2, np.concatenate([vertex_map, lookup[np.where(extra >= 0, extra, -1)]]), said, left
