"""Options shared by ``texture``, ``render`` and ``flatten``."""

from __future__ import annotations

import argparse

import numpy as np

from conformap.cli._options import add_density_option, add_map_options


def add_image_args(p: argparse.ArgumentParser, *, scalar: bool = False, layout: bool = False) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--image", metavar="IMG", help="texture image (PNG, JPEG); default: a built-in photograph")
    g.add_argument("--grid", action="store_true", help="latitude/longitude grid lines")
    g.add_argument("--checker", action="store_true", help="checkerboard")
    if scalar:
        g.add_argument(
            "--scalar",
            metavar="FILE",
            help="colour by per-vertex values instead: FreeSurfer morphometry (lh.curv, "
            "lh.thickness), .mgh/.mgz, GIFTI shape (.gii), .npy or text, one per line",
        )
    if layout:
        p.add_argument(
            "--layout",
            choices=("latlong", "octahedral"),
            default="latlong",
            help="the sphere on the image: latlong (longitude across, latitude up; the image given is one) or "
            "octahedral (one square without pole fans; the image given, latitude/longitude, is redrawn in it)",
        )
    p.add_argument("--uv-scale", type=_finite, default=1.0, metavar="S", help="repeat the image S times (default 1)")
    p.add_argument("--uv-rotate", type=_finite, default=0.0, metavar="DEG", help="rotate the image (degrees)")
    shift = {"nargs": 2, "default": (0.0, 0.0), "metavar": ("DU", "DV"), "help": "shift the image"}
    p.add_argument("--uv-shift", type=_finite, **shift)


def _finite(text: str) -> float:
    """A finite number (NaN or inf would make every texture coordinate NaN)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def add_upright_map_args(p: argparse.ArgumentParser) -> None:
    """The map options of a command that maps with the poles upright (texture, bake, render, view:
    :func:`conformap.job.pole_map`): the north pole by default the highest vertex along ``--up``,
    ``--density`` and ``--up``."""
    add_map_options(p, north_default="the highest vertex (along --up)", aliases=True)
    add_density_option(p)
    add_up_arg(p)


def add_up_arg(p: argparse.ArgumentParser, purpose: str = "for the views and the default pole") -> None:
    """``--up``, the same in every command (:func:`conformap.render.up_axis`)."""
    p.add_argument(
        "--up",
        choices=("x", "y", "z", "auto"),
        default=None,
        help=f"the model's up axis, {purpose} (auto, the default: y for glTF and z for FreeSurfer and GIFTI, as "
        "they define; for OBJ, PLY, OFF and STL the longer of y and z where it is 10%% longer, else y for OBJ "
        "and PLY, z for STL and OFF; the report says which and why)",
    )
