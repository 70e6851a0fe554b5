"""Offscreen images of textured or coloured surfaces (PyVista/VTK, no screen needed).

Needs the ``render`` extra (pyvista, which brings VTK wheels that render offscreen
with pip packages alone). :func:`offscreen_available` says whether a renderer can
start here, without risking the calling process.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ._optional import require

__all__ = ["View", "render_surface", "offscreen_available", "tile"]

#: A camera direction: (azimuth, elevation) in degrees about the surface's centre;
#: (0, 0) looks along -y at the xz-plane (front), (90, 0) from the side, (0, 90) from above.
View = tuple[float, float]

VIEWS = {"front": (0.0, 0.0), "side": (90.0, 0.0), "back": (180.0, 0.0), "top": (0.0, 89.0), "bottom": (0.0, -89.0)}
#: The camera sits this many bounding radii from the centre (before the view is fitted), and views
#: within 90 - POLAR_VIEW degrees of a pole look with y up instead of z.
CAMERA_DISTANCE = 3.2
POLAR_VIEW = 80.0


@functools.lru_cache(maxsize=1)
def offscreen_available() -> tuple[bool, str]:
    """Whether an offscreen PyVista renderer starts on this machine, and why not.

    The probe runs in a child process, so a missing OpenGL cannot take this one down.

    Returns
    -------
    ok : bool
    reason : str
    """
    code = (
        "import pyvista as pv\n"
        "p = pv.Plotter(off_screen=True, window_size=(16, 16))\n"
        "p.add_mesh(pv.Sphere())\n"
        "img = p.screenshot(return_img=True)\n"
        "assert img.shape[0] == 16\n"
    )
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"offscreen renderer probe failed: {exc}"
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no output"])[-1]
        return False, f"no offscreen renderer (pyvista/VTK): {last}"
    return True, "ok"


def _polydata(V: np.ndarray, F: np.ndarray):
    pv = require("pyvista", extra="render", feature="rendering")
    faces = np.hstack([np.full((len(F), 1), 3), np.asarray(F)]).ravel()
    return pv.PolyData(np.asarray(V, dtype=float), faces)


def render_surface(
    V: np.ndarray,
    F: np.ndarray,
    *,
    uv: np.ndarray | None = None,
    image: np.ndarray | None = None,
    scalars: np.ndarray | None = None,
    scalar_name: str = "value",
    cmap: str = "coolwarm",
    clim: tuple[float, float] | None = None,
    views: Sequence[View | str] = ("front",),
    size: tuple[int, int] = (640, 480),
    inside: bool = False,
    title: str | None = None,
    path: str | os.PathLike | None = None,
) -> np.ndarray:
    """Render a surface offscreen from one or more views, side by side.

    Parameters
    ----------
    V : (k, 3) float array
    F : (m, 3) int array
    uv : (k, 2) float array, optional
        Texture coordinates (with ``image``).
    image : (h, w, 3) uint8 array, optional
        Texture; row 0 is the top (``v = 1``).
    scalars : (k,) float array, optional
        Per-vertex values to colour by, with a colour bar (instead of a texture).
    scalar_name, cmap, clim
        Colour bar title, matplotlib colour map name and range.
    views : sequence of (azimuth, elevation) or names in :data:`VIEWS`
    size : (width, height) of each view in pixels
    inside : bool
        Cut away the half of the surface facing the camera, to show the inside.
    title : str, optional
        Text in the first view's corner.
    path : str or path-like, optional
        Also write the image there as PNG (atomically).

    Returns
    -------
    img : (height, width * len(views), 3) uint8 array
    """
    pv = require("pyvista", extra="render", feature="rendering")
    mesh = _polydata(V, F)
    texture = None
    if uv is not None and image is not None:
        mesh.active_texture_coordinates = np.asarray(uv, dtype=float)
        # Row 0 of our images is the top (v = 1); pyvista's Texture makes that VTK's bottom-up layout.
        texture = pv.Texture(np.ascontiguousarray(np.asarray(image)[:, :, :3]))
        texture.repeat = True
        texture.interpolate = True
    if scalars is not None:
        mesh.point_data[scalar_name] = np.asarray(scalars, dtype=float)
    look = {"texture": texture, "scalars": scalar_name if scalars is not None else None, "cmap": cmap, "clim": clim}
    centre = np.asarray(V, dtype=float).mean(axis=0)
    look["frame"] = (centre, float(np.linalg.norm(np.asarray(V) - centre, axis=1).max()))
    panels = [
        _panel(pv, mesh, VIEWS[view] if isinstance(view, str) else view, size, inside, look, title if i == 0 else None)
        for i, view in enumerate(views)
    ]
    img = tile(panels)
    if path is not None:
        from .export import write_png

        write_png(Path(path), img)
    return img


def _panel(pv, mesh, view: View, size, inside: bool, look: dict, title: str | None) -> np.ndarray:
    """One view of the surface: camera on ``(azimuth, elevation)``, textured, coloured or plain."""
    centre, radius = look["frame"]
    az, el = view
    a, e = np.radians(az), np.radians(el)
    direction = np.array([np.sin(a) * np.cos(e), -np.cos(a) * np.cos(e), np.sin(e)])
    shown = mesh.clip(normal=direction, origin=centre, invert=True) if inside else mesh
    p = pv.Plotter(off_screen=True, window_size=size)
    p.set_background("white")
    kw = {"smooth_shading": True, "specular": 0.2}
    if look["texture"] is not None:
        p.add_mesh(shown, texture=look["texture"], **kw)
    elif look["scalars"] is not None:
        name = look["scalars"]
        bar = {"title": name, "color": "black", "vertical": True}
        p.add_mesh(shown, scalars=name, cmap=look["cmap"], clim=look["clim"], scalar_bar_args=bar, **kw)
    else:
        p.add_mesh(shown, color="lightsteelblue", **kw)
    p.camera.focal_point = centre
    p.camera.position = centre + CAMERA_DISTANCE * radius * direction
    p.camera.up = (0, 0, 1) if abs(el) < POLAR_VIEW else (0, 1, 0)
    p.reset_camera()  # keeps the direction, fits the surface in the frame
    if title:
        p.add_text(title, font_size=10, color="black")
    img = p.screenshot(return_img=True)[..., :3]
    p.close()
    return img


def tile(images: Sequence[np.ndarray], columns: int | None = None) -> np.ndarray:
    """Put equally sized images side by side (``columns`` per row), white padding.

    Parameters
    ----------
    images : sequence of (h, w, 3) uint8 arrays
    columns : int, optional; default all in one row

    Returns
    -------
    img : uint8 array
    """
    images = [np.asarray(im)[..., :3] for im in images]
    h = max(im.shape[0] for im in images)
    w = max(im.shape[1] for im in images)
    cols = columns or len(images)
    rows = -(-len(images) // cols)
    out = np.full((rows * h, cols * w, 3), 255, dtype=np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, cols)
        out[r * h : r * h + im.shape[0], c * w : c * w + im.shape[1]] = im
    return out
