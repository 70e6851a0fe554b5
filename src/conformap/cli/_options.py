"""The map options every mapping command takes (``map``, ``texture``, ``render``), built from :data:`CLI_FIELDS`."""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from ..options import CLI_FIELDS, MapOptions

#: Old spellings kept for one release: (command, old flag) -> field.
ALIASES = {"--pole": "north"}


def add_map_options(p: argparse.ArgumentParser, *, north_default: str | None = None, aliases: bool = False) -> None:
    """Add the map options of :class:`~conformap.options.MapOptions` to a subcommand's parser.

    ``north_default`` says in ``--north``'s help what the command does without one;
    ``aliases`` adds the old spellings (``--pole`` for ``--north``), said in the help.
    """
    g = p.add_argument_group("map options")
    for name, spec in CLI_FIELDS.items():
        kw = {k: v for k, v in spec.items() if k != "flag"}
        flags = [spec["flag"]]
        if name == "north" and north_default:
            kw["help"] += f"; default: {north_default}"
        if aliases:
            old = [flag for flag, field in ALIASES.items() if field == name]
            if old:
                flags += old
                kw["help"] += f" ({', '.join(old)}: the old spelling, kept for one release)"
        g.add_argument(*flags, dest=name, default=None, **kw)


def map_options(args: argparse.Namespace, north_default: Callable[[], int] | None = None) -> MapOptions:
    """The :class:`~conformap.options.MapOptions` of parsed arguments.

    ``north_default`` gives the north pole vertex when neither ``--north`` nor
    ``--north-point`` was given (``texture`` and ``render`` put a pole at a vertex, so no
    triangle has one inside).
    """
    values = {name: getattr(args, name) for name in CLI_FIELDS if getattr(args, name) is not None}
    if north_default is not None and "north" not in values and "north_point" not in values:
        values["north"] = north_default()
    return MapOptions(**values)


#: ``--remove-handles``'s default SIZE (:data:`conformap.prepare.HANDLE_SIZE`, kept here so the parser loads no numpy).
HANDLE_SIZE_DEFAULT = 0.05
#: ``--target``: what ``auto`` picks is said in :func:`prepared_pieces`.
TARGET_CHOICES = ("auto", "sphere", "disk", "plane")


def add_surface_options(p: argparse.ArgumentParser, *, pieces: bool = True) -> None:
    """``--target``, ``--boundary`` and (``pieces``) ``--fill-holes``, ``--repair``, ``--component``."""
    g = p.add_argument_group("surface options")
    g.add_argument(
        "--target",
        choices=TARGET_CHOICES,
        default="auto",
        help="map onto the sphere, the unit disk or into the plane (free boundary); auto (default): the sphere for a "
        "closed surface (or with --fill-holes), the disk for one with one boundary loop",
    )
    g.add_argument(
        "--boundary",
        choices=("conformal", "arclength"),
        default="conformal",
        help="disk maps: the boundary slides along the circle as the refinement lowers the angle error "
        "(conformal, default) or stays where arc length puts it",
    )
    if not pieces:
        return
    g.add_argument(
        "--fill-holes",
        nargs="?",
        type=int,
        const=-1,
        default=None,
        metavar="MAX_EDGES",
        help="close boundary loops (of at most MAX_EDGES edges, if given) with a fan around an added vertex, "
        "which the output leaves out; for --target disk all but the largest loop",
    )
    g.add_argument(
        "--remove-handles",
        nargs="?",
        type=float,
        const=HANDLE_SIZE_DEFAULT,
        default=None,
        metavar="SIZE",
        help="cut tiny handles (loops around them at most SIZE times the bounding box's diagonal, default "
        f"{HANDLE_SIZE_DEFAULT:g}) and cap both sides; the added vertices are left out of the output",
    )
    g.add_argument(
        "--repair",
        action="store_true",
        help="repair the mesh first, as conformap repair does (merge duplicate vertices, drop degenerate, duplicate "
        "and stray elements, orient consistently, split pinched vertices); the changes are reported",
    )
    g.add_argument(
        "--component",
        metavar="largest|all|N",
        help="map only the largest connected piece, each piece (NAME.partK.EXT each), or piece N (0 the "
        "largest); what is left out is reported, and NAME.vertex_map.txt gives each output vertex's input index",
    )


def prepared_pieces(args: argparse.Namespace, mf):
    """The pieces to map (:func:`conformap.prepare.pieces`), from the surface options."""
    from .._exceptions import OptionError
    from ..prepare import pieces

    fill = args.fill_holes is not None
    if fill and args.fill_holes != -1 and args.fill_holes < 3:
        raise OptionError(f"--fill-holes MAX_EDGES must be at least 3, got {args.fill_holes}")
    component = args.component
    if component is not None and component not in ("largest", "all"):
        component = _whole_number(component)
    V, F, vertex_map, said, changed = mf.V, mf.F, None, [], False
    if getattr(args, "repair", False):
        from ..repair import repair_mesh, require_faces

        V, F, vertex_map, rep = repair_mesh(V, F)
        require_faces(F, rep)
        changed = rep.changed
        said = [f"repair: {line}" for line in rep.lines()] or ["repair: nothing to repair"]
    handles = getattr(args, "remove_handles", None)
    if handles is not None and not 0 < handles < float("inf"):
        raise OptionError(f"--remove-handles SIZE must be a positive number, got {handles!r}")
    parts = pieces(
        V,
        F,
        component=component,
        fill=fill,
        max_hole_edges=None if args.fill_holes in (None, -1) else args.fill_holes,
        keep_loops=1 if args.target in ("disk", "plane") else 0,
        handles=handles,
    )
    if vertex_map is not None:
        for p in parts:
            p.vertices = vertex_map[p.vertices]
            p.faces_changed = p.faces_changed or changed
            p.notes[:0] = said
    return parts


def resolve_target(args: argparse.Namespace, V, F) -> str:
    """``--target``, with ``auto`` resolved for a mesh: the disk for one boundary loop, else the sphere.

    (A mesh whose faces do not index its vertices goes to the sphere map, whose checks name the problem.)
    """
    from ..prepare import boundary_loop_count

    if args.target != "auto":
        return args.target
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1:] != (3,) or not len(F) or F.dtype.kind not in "iu":
        return "sphere"
    if F.min() < 0 or F.max() >= len(V):
        return "sphere"
    return "disk" if boundary_loop_count(F) == 1 else "sphere"


def _whole_number(text: str) -> int:
    from .._exceptions import OptionError

    try:
        return int(text)
    except ValueError:
        raise OptionError(f"--component must be largest, all or a piece's number, got {text!r}") from None


#: The map options a disk or plane map takes (the rest place the sphere's puncture, poles and gauge).
DISK_FIELDS = ("quality", "refine_iterations")


def sphere_or_disk(args: argparse.Namespace, V, F, progress, north_default: Callable[[], int] | None = None):
    """Map a mesh onto its target (:func:`resolve_target`) with the command's options: a SphereMap or a DiskMap.

    ``north_default`` as for :func:`map_options` (sphere maps only).
    """
    from .._exceptions import OptionError

    target = resolve_target(args, V, F)
    if target == "sphere":
        from ..sphere import SphereMapper

        opts = map_options(args, north_default)
        mapper = SphereMapper(V, F, solver=opts.solver, progress=progress)
        return mapper.map(options=opts, progress=progress)
    from ..disk import disk_map

    given = [CLI_FIELDS[n]["flag"] for n in CLI_FIELDS if n not in DISK_FIELDS and getattr(args, n, None) is not None]
    if given:
        raise OptionError(f"{', '.join(given)} apply to sphere maps only, not to --target {target}")
    kw = {n: getattr(args, n) for n in DISK_FIELDS if getattr(args, n, None) is not None}
    return disk_map(V, F, target=target, boundary=args.boundary, progress=progress, **kw)


def add_scene_mesh_arg(p: argparse.ArgumentParser) -> None:
    """``--scene-mesh NAME``: the mesh of a glTF scene to read (default: all of them, merged)."""
    p.add_argument(
        "--scene-mesh",
        metavar="NAME",
        help="glTF input: read only this node or mesh of the scene (default: every mesh, merged in the scene's order)",
    )


def read_input(args: argparse.Namespace):
    """The command's input mesh (with ``--scene-mesh`` for a glTF scene)."""
    from ..io import read_mesh

    return read_mesh(args.input, mesh=getattr(args, "scene_mesh", None))
