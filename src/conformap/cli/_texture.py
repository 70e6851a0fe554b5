"""Options and steps shared by ``texture``, ``render``, ``demo`` and ``gallery``."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from .. import texture as tx
from ..disk import DiskMap
from ..sphere import SphereMap
from ._options import sphere_or_disk

PHOTO = "photograph (Grace Hopper, from matplotlib's sample data)"


def add_image_args(p: argparse.ArgumentParser, *, scalar: bool = False) -> None:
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


def add_up_arg(
    p: argparse.ArgumentParser,
    purpose: str = "for the views and the default pole",
    default: tuple[str, str] | None = None,
) -> None:
    """``--up``; ``default``: an axis and why, for a command whose inputs have a usual one (else ``auto``)."""
    said = f"default {default[0]}: {default[1]}; auto" if default else "auto (the default)"
    p.add_argument(
        "--up",
        choices=("x", "y", "z", "auto"),
        default=None,
        help=f"the model's up axis, {purpose} ({said}: by the file format, y for glTF, OBJ and PLY, z for STL, OFF "
        "and neuroimaging formats; the report says which)",
    )
    p.set_defaults(up_default=default)


def resolved_up(args: argparse.Namespace, mf) -> tuple[str, str]:
    """``--up`` for a file read (``auto`` by its format; not given: the command's default) and why."""
    from ..render import up_axis

    up, default = getattr(args, "up", None), getattr(args, "up_default", None)
    if up is None and default is not None:
        return default[0], f"the default: {default[1]}"
    return up_axis(up or "auto", mf.format)


def pole_map(
    V: np.ndarray, F: np.ndarray, args: argparse.Namespace, progress=None, up: str = "z"
) -> SphereMap | DiskMap:
    """The map of the command's options: on the sphere, its north pole at a vertex (default: the highest
    along ``up``), or (``--target``) the disk or plane."""
    axis = "xyz".index(up)
    return sphere_or_disk(args, V, F, progress, north_default=lambda: int(np.argmax(np.asarray(V)[:, axis])))


def choose_image(args: argparse.Namespace, square: bool = False, loaded: np.ndarray | None = None):
    """The texture image of the options and its name; ``square``: for texture coordinates of equal scale
    in u and v (a disk map's), whose checkerboard then has square cells (a sphere's has twice as many
    across); ``loaded``: ``--image`` already read (commands read it before the map, so a bad image
    fails at once)."""
    if getattr(args, "image", None):
        return (tx.load_image(args.image) if loaded is None else loaded), str(args.image)
    if getattr(args, "grid", False):
        return tx.grid_texture(), "grid"
    if getattr(args, "checker", False):
        return tx.checkerboard(squares=(16, 16) if square else (16, 8)), "checkerboard"
    return tx.photo_texture(), PHOTO


def textured(
    V: np.ndarray, F: np.ndarray, m: SphereMap | DiskMap, args: argparse.Namespace
) -> tuple[tx.UVMesh, dict[str, Any]]:
    """Texture coordinates of the map, with the affine change of the options, and their report.

    A sphere map's are its longitude and latitude (split at the date line and the poles); a disk
    or plane map's come straight from it, no vertex split.
    """
    if isinstance(m, DiskMap):
        t = tx.UVMesh(np.asarray(V, dtype=float), np.asarray(F), m.uv, np.arange(len(V)))
    else:
        t = tx.texture_coordinates(V, F, m.S)
    t.UV = tx.affine_uv(t.UV, scale=args.uv_scale, rotate=args.uv_rotate, shift=tuple(args.uv_shift))
    return t, texture_report(t)


def texture_report(t: tx.UVMesh) -> dict[str, Any]:
    """The seam and pole figures of a textured mesh, for the map report."""
    return {
        "output_vertices": int(len(t.V)),
        "seam_faces": t.seam_faces,
        "pole_faces": t.pole_faces,
        "pole_inside": t.pole_inside,
        "max_u_span": float(t.u_span().max()),
    }
