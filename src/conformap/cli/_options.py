"""The map options every mapping command takes (``map``, ``texture``, ``render``), built from :data:`CLI_FIELDS`."""

from __future__ import annotations

import argparse
import dataclasses

from conformap.maps.options import CLI_FIELDS

#: Old spellings kept for one release: (command, old flag) -> field.
ALIASES = {"--pole": "north"}


def add_map_options(p: argparse.ArgumentParser, *, north_default: str | None = None, aliases: bool = False) -> None:
    """Add the map options of :class:`~conformap.maps.options.MapOptions` to a subcommand's parser.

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


def job_from_args(cls, args: argparse.Namespace, **given):
    """A job of the library (:mod:`conformap.job`) from parsed arguments: every field the command has,
    the map options it was given, and ``given``."""
    fields = {f.name for f in dataclasses.fields(cls)} - {"options"}
    values = {name: getattr(args, name) for name in fields if getattr(args, name, None) is not None}
    options = {name: getattr(args, name) for name in CLI_FIELDS if getattr(args, name, None) is not None}
    return cls(**{**values, "options": options, **given})


def job_fields(cls, args: argparse.Namespace) -> dict:
    """The fields of the job the arguments give, but ``input`` and ``output`` and those left at their
    defaults (a batch's job for every surface)."""
    job = job_from_args(cls, args, input="", output="")
    out = {}
    for f in dataclasses.fields(cls):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if f.name not in ("input", "output") and getattr(job, f.name) != default:
            out[f.name] = getattr(job, f.name)
    return out


#: ``--remove-handles``'s default SIZE (:data:`conformap.mesh.prepare.HANDLE_SIZE`, kept here so the
#: parser loads no numpy).
HANDLE_SIZE_DEFAULT = 0.05
#: ``--target``: what ``auto`` picks is said in :func:`conformap.job.resolve_target`.
TARGET_CHOICES = ("auto", "sphere", "disk", "plane")


def add_density_option(p: argparse.ArgumentParser) -> None:
    """``--density OVERLAY``, for the commands that map one surface."""
    p.add_argument(
        "--density",
        metavar="OVERLAY",
        help="with --balance: the area each part of the surface gets, in proportion to this per-vertex file "
        "(FreeSurfer morphometry, .mgh, .gii, .npy, .txt; values above 0): more texture where it is higher",
    )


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


def add_scene_mesh_arg(p: argparse.ArgumentParser) -> None:
    """``--scene-mesh NAME``: the mesh of a glTF scene to read (default: all of them, merged)."""
    p.add_argument(
        "--scene-mesh",
        metavar="NAME",
        help="glTF input: read only this node or mesh of the scene (default: every mesh, merged in the scene's order)",
    )


def read_input(args: argparse.Namespace):
    """The command's input mesh (with ``--scene-mesh`` for a glTF scene)."""
    from conformap.io import read_mesh

    return read_mesh(args.input, mesh=getattr(args, "scene_mesh", None))
