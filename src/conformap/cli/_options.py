"""The map options every mapping command takes (``map``, ``texture``, ``render``), built from :data:`CLI_FIELDS`."""

from __future__ import annotations

import argparse
from collections.abc import Callable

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
