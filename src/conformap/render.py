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
from typing import Any

import numpy as np

from conformap._optional import held_signals, require
from conformap.mesh.projection import up_rotation

__all__ = [
    "render_mesh",
    "View",
    "render_surface",
    "flat_figure",
    "colour_range",
    "offscreen_available",
    "tile",
    "UP_BY_FORMAT",
    "up_axis",
]

#: A camera direction: (azimuth, elevation) in degrees about the surface's centre;
#: (0, 0) looks along -y at the xz-plane (front), (90, 0) from the side, (0, 90) from above.
View = tuple[float, float]

#: The up axis ``--up auto`` takes for each file format, and why: glTF is y-up by its specification,
#: the neuroimaging formats are RAS (superior is +z); OBJ and PLY most often come y-up (Blender's
#: and Maya's exports, the Stanford scans, spot and the armadillo), STL (CAD, 3D printing) z-up,
#: but these four say nothing, so their conventions yield to the mesh's shape (:func:`up_axis`).
UP_BY_FORMAT = {
    "gltf": ("y", "glTF is y-up by its specification"),
    "obj": ("y", "OBJ files are most often y-up"),
    "ply": ("y", "PLY files are most often y-up"),
    "off": ("z", "OFF files say nothing; z taken"),
    "stl": ("z", "STL files are most often z-up"),
    "freesurfer": ("z", "FreeSurfer surfaces are RAS: superior is +z"),
    "gifti": ("z", "GIFTI surfaces are RAS: superior is +z"),
}

#: Formats whose up axis is part of their definition (else the mesh's shape may overrule the habit).
UP_BY_SPECIFICATION = ("gltf", "freesurfer", "gifti")

#: ``auto`` takes the longer of y and z as up where it is longer than the other by this factor:
#: statues, vases and busts stand on their long axis (the Choi vase and David are z-up, 1.67x and
#: 1.22x as long along z as along y; spot, 0.98x, stays y as OBJ's habit says).
UP_BY_LENGTH = 1.1


UP_AXES = ("x", "y", "z")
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


def up_axis(up: str, fmt: str | None = None, V: np.ndarray | None = None) -> tuple[str, str]:
    """The up axis for ``up`` (``"x"``, ``"y"``, ``"z"`` or ``"auto"``) and why.

    ``auto`` takes the axis the file format defines (glTF, FreeSurfer, GIFTI); for the formats
    that say nothing (OBJ, PLY, OFF, STL) the longer of y and z where the mesh ``V`` is
    :data:`UP_BY_LENGTH` times as long along it as along the other, else the format's habit
    (:data:`UP_BY_FORMAT`). A brain hemisphere stored as OBJ is longest front to back: give ``z``.

    Examples
    --------
    >>> up_axis("auto", "gltf")
    ('y', 'auto: glTF is y-up by its specification')
    >>> up_axis("z", "obj")
    ('z', 'given')
    >>> import numpy as np
    >>> up_axis("auto", "obj", np.array([[0.0, 0, 0], [1, 1, 3]]))
    ('z', 'auto: the mesh is 3x as long along z as along y (OBJ files say nothing)')
    """
    if up != "auto":
        if up not in UP_AXES:
            raise ValueError(f"up must be x, y, z or auto, not {up!r}")
        return up, "given"
    axis, why = UP_BY_FORMAT.get(fmt or "", ("z", "the format says nothing; z taken"))
    if fmt not in UP_BY_SPECIFICATION and V is not None and len(V):
        y, z = np.ptp(np.asarray(V, dtype=float)[:, 1:3], axis=0)
        longer, ratio = ("z", z / y) if z >= y else ("y", y / z if z else np.inf)
        if ratio >= UP_BY_LENGTH:
            other = "y" if longer == "z" else "z"
            said = (fmt or "the format").upper() + " files" if fmt else "the format"
            return (
                longer,
                f"auto: the mesh is {ratio:.3g}x as long along {longer} as along {other} ({said} say nothing)",
            )
    return axis, f"auto: {why}"


@functools.cache
def pyvista():
    """PyVista, with VTK's logger told to print only errors on stderr.

    Offscreen, VTK first tries an X display and logs a warning when there is none
    (``vtkXOpenGLRenderWindow ... bad X server connection``) before it renders with EGL or OSMesa
    all the same: noise on every command's stderr. Real errors still show.
    """
    with held_signals():  # (and VTK's logger, which sets handlers of its own, set up inside: ours are put back)
        pv = require("pyvista", extra="render", feature="rendering")
        require("pyvista.plotting", extra="render", feature="rendering")  # (VTK's rendering, loaded lazily)
        try:
            from vtkmodules.vtkCommonCore import vtkLogger
        except ImportError:  # (a VTK without its logger: nothing to quieten)
            return pv
        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
    return pv


def _polydata(V: np.ndarray, F: np.ndarray):
    pv = pyvista()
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
    scalar_bar: bool = True,
    up: str = "z",
    labels: bool = True,
    lit: bool = True,
) -> np.ndarray:
    """Render a surface offscreen from one or more views, side by side, each filling its panel.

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
        Cut away the half of the surface facing the camera, to show the inside; the cut's
        section is drawn in see-through grey inside a black outline.
    title : str, optional
        Text in the first view's corner.
    path : str or path-like, optional
        Also write the image there as PNG (atomically).
    scalar_bar : bool
        Draw a colour bar with ``scalars`` (off when a figure draws one of its own).
    up : {"x", "y", "z"}
        The model's up axis: the views turn with it (:func:`conformap.mesh.projection.up_rotation`),
        so ``top`` looks down on it.
    labels : bool
        Name each panel's view in its lower left corner.
    lit : bool
        Light the surface (False: a texture shows as it is, e.g. one with baked lighting).

    Returns
    -------
    img : (height, width * len(views), 3) uint8 array
    """
    pv = pyvista()
    V = np.asarray(V, dtype=float) @ up_rotation(up).T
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
    look = {
        "texture": texture,
        "scalars": scalar_name if scalars is not None else None,
        "cmap": cmap,
        "clim": clim,
        "bar": scalar_bar,
        "lit": lit,
    }
    centre = np.asarray(V, dtype=float).mean(axis=0)
    look["frame"] = (centre, float(np.linalg.norm(np.asarray(V) - centre, axis=1).max()))
    panels = []
    for i, view in enumerate(views):
        look["bar"] = scalar_bar and i == len(views) - 1  # one colour bar per figure: in the last panel
        look["label"] = view_label(view) if labels else None
        angles = VIEWS[view] if isinstance(view, str) else view
        with held_signals():  # (a signal inside VTK's native code crashed the process)
            panels.append(_panel(pv, mesh, angles, size, inside, look, title if i == 0 else None))
    img = tile(panels)
    if path is not None:
        from conformap.texture.export import write_png

        write_png(Path(path), img)
    return img


def render_mesh(
    mesh: Any,
    F: np.ndarray | None = None,
    *,
    image: np.ndarray | None = None,
    scalars: np.ndarray | None = None,
    views: Sequence[View | str] = ("front",),
    size: tuple[int, int] = (640, 480),
    up: str = "z",
    inside: bool = False,
    path: str | os.PathLike | None = None,
) -> np.ndarray:
    """Render a textured mesh (a :class:`~conformap.texture.UVMesh`) or a surface ``V, F`` offscreen: an image.

    Parameters
    ----------
    mesh : UVMesh or (n, 3) float array
        A textured mesh from :func:`conformap.texture_mesh`, or vertex positions (then ``F``).
    F : (m, 3) int array, optional
    image : (h, w, 3) uint8 array, optional
        The texture (default: the built-in photograph, :func:`conformap.texture.photo_texture`).
    scalars : (n,) float array, optional
        Colour the surface by these per-vertex values instead (with a colour bar).
    views, size, up, inside, path
        As :func:`render_surface`.

    Returns
    -------
    img : (height, width * len(views), 3) uint8 array

    Examples
    --------
    >>> import conformap
    >>> from conformap.render import offscreen_available
    >>> t = conformap.texture_mesh(*conformap.gallery.icosphere(2), quality="fast")
    >>> img = conformap.render_mesh(t, views=["front", "side"], size=(64, 48)) if offscreen_available()[0] else None
    >>> img is None or img.shape == (48, 128, 3)
    True
    """
    from conformap.texture import UVMesh, photo_texture

    look = {"views": views, "size": size, "up": up, "inside": inside, "path": path}
    if not isinstance(mesh, UVMesh):
        if F is None:
            raise ValueError("render_mesh needs F with vertex positions (or a UVMesh from texture_mesh)")
        return render_surface(mesh, F, scalars=scalars, **look)
    if scalars is not None:
        return render_surface(mesh.V, mesh.F, scalars=np.asarray(scalars)[mesh.vertex_map], **look)
    img = image if image is not None else photo_texture()
    return render_surface(mesh.V, mesh.F, uv=mesh.UV, image=img, **look)


def view_label(view: View | str) -> str:
    """A panel's name for its view: ``"front"``, or ``"azimuth 30, elevation 20"``."""
    if isinstance(view, str):
        return view
    return f"azimuth {view[0]:g}, elevation {view[1]:g}"


#: The share of a panel's width or height the surface fills (the rest is margin).
FILL = 0.82


def _panel(pv, mesh, view: View, size, inside: bool, look: dict, title: str | None) -> np.ndarray:
    """One view of the surface: camera on ``(azimuth, elevation)``, textured, coloured or plain, framed to fill."""
    centre, radius = look["frame"]
    az, el = view
    a, e = np.radians(az), np.radians(el)
    direction = np.array([np.sin(a) * np.cos(e), -np.cos(a) * np.cos(e), np.sin(e)])
    shown = mesh.clip(normal=direction, origin=centre, invert=True) if inside else mesh
    p = pv.Plotter(off_screen=True, window_size=size)
    p.set_background("white")
    kw = {"smooth_shading": True, "specular": 0.2} if look.get("lit", True) else {"lighting": False}
    if look["texture"] is not None:
        p.add_mesh(shown, texture=look["texture"], **kw)
    elif look["scalars"] is not None:
        name = look["scalars"]
        bar = {
            "title": name,
            "color": "black",
            "vertical": True,
            "position_x": 0.84,
            "position_y": 0.12,
            "width": 0.07,
            "height": 0.76,
            "fmt": "%.3g",
            "title_font_size": 12,
            "label_font_size": 11,
        }
        p.add_mesh(
            shown,
            scalars=name,
            cmap=look["cmap"],
            clim=look["clim"],
            scalar_bar_args=bar,
            show_scalar_bar=look["bar"],
            **kw,
        )
    else:
        p.add_mesh(shown, color="lightsteelblue", **kw)
    if inside:  # the cut: a see-through grey section in a dark outline, so that it reads as cut open
        rim = mesh.slice(normal=direction, origin=centre)
        if rim.n_points:
            cap = _cut_cap(pv, rim)
            if cap is not None:
                p.add_mesh(cap, color=CAP_COLOUR, opacity=CAP_OPACITY, lighting=False)
            p.add_mesh(rim, color="black", line_width=3)
    p.camera.focal_point = centre
    p.camera.position = centre + CAMERA_DISTANCE * radius * direction
    p.camera.up = (0, 0, 1) if abs(el) < POLAR_VIEW else (0, 1, 0)
    p.reset_camera()  # keeps the direction, fits the surface's bounding sphere in the frame
    _fill_frame(p, p.screenshot(return_img=True)[..., :3], size, look["bar"] and look["scalars"] is not None)
    # (pixel positions: a corner annotation scales its font with the text's length, so labels differed)
    if title:  # (as large as fits the panel whole: about one font size per character, in pixels)
        font = int(max(8, min(13, 0.9 * (size[0] - 16) / max(len(title), 1))))
        p.add_text(title, font_size=font, color="black", position=(8, size[1] - 2 * font - 4))
    if look.get("label"):
        p.add_text(look["label"], font_size=10, color="dimgray", position=(8, 6))
    img = p.screenshot(return_img=True)[..., :3]
    p.close()
    return img


#: The cut's section in an ``inside`` view: a grey unlike any texture's, see-through so that what
#: lies inside a solid still shows (a vase's wall is a narrow ring, a cow's body a whole disk).
CAP_COLOUR = "#8c8c8c"
CAP_OPACITY = 0.55


def _cut_cap(pv, rim):
    """The section bounded by the cut's lines ``rim`` (a slice), triangulated; None if it bounds nothing.

    VTK's contour triangulator fills non-convex loops and leaves the holes of nested ones (a
    vase's wall is a ring): it works on the seam-split meshes that carry a texture, where a
    closed-surface clip would not.
    """
    from vtkmodules.vtkFiltersGeneral import vtkContourTriangulator

    fill = vtkContourTriangulator()
    fill.SetInputData(rim)
    fill.Update()
    cap = pv.wrap(fill.GetOutput())
    return cap if cap.n_cells else None


def _fill_frame(p, img: np.ndarray, size, bar: bool) -> None:
    """Pan and zoom the camera so the surface in ``img`` (a first render) fills :data:`FILL` of the panel.

    (The bounding sphere ``reset_camera`` fits leaves long thin shapes small and off centre.)
    A colour bar keeps the panel's right sixth for itself.
    """
    drawn = np.any(img != 255, axis=2)  # (the background is pure white; a lit white square is not quite)
    ink = np.flatnonzero(drawn.any(axis=0)), np.flatnonzero(drawn.any(axis=1))
    if not ink[0].size or not ink[1].size:
        return
    w, h = size
    usable_w = w * (0.8 if bar else 1.0)
    (x0, x1), (y0, y1) = (ink[0][[0, -1]]), (ink[1][[0, -1]])
    cam = p.camera
    distance = float(np.linalg.norm(np.subtract(cam.position, cam.focal_point)))
    per_pixel = 2.0 * distance * np.tan(np.radians(cam.view_angle) / 2.0) / h
    forward = np.subtract(cam.focal_point, cam.position) / distance
    up = np.asarray(cam.up, dtype=float)
    up = up - forward * float(up @ forward)
    up /= np.linalg.norm(up)
    right = np.cross(forward, up)
    dx = ((x0 + x1) / 2.0 - usable_w / 2.0) * per_pixel
    dy = -((y0 + y1) / 2.0 - h / 2.0) * per_pixel  # (image rows run down)
    shift = dx * right + dy * up
    cam.focal_point = tuple(np.add(cam.focal_point, shift))
    cam.position = tuple(np.add(cam.position, shift))
    cam.zoom(FILL * min(usable_w / max(x1 - x0 + 1, 1), h / max(y1 - y0 + 1, 1)))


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


def colour_range(values: np.ndarray) -> tuple[tuple[float, float], str]:
    """A colour range and map for per-vertex values: symmetric about 0 (``coolwarm``) when they take
    both signs, else their 2nd to 98th percentiles (``viridis``); outliers do not wash it out."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    lo, hi = (float(x) for x in np.percentile(v, [2, 98])) if v.size else (0.0, 1.0)
    if lo < 0 < hi:
        lim = float(np.percentile(np.abs(v), 98))
        return (-lim, lim), "coolwarm"
    return ((lo, hi) if hi > lo else (lo - 0.5, lo + 0.5)), "viridis"


def flat_figure(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    values: np.ndarray,
    *,
    projection: str = "latlong",
    label: str = "value",
    views: Sequence[View | str] = ("side",),
    size: tuple[int, int] = (480, 420),
    title: str | None = None,
    path: str | os.PathLike | None = None,
) -> np.ndarray:
    """Three panels coloured alike, with one colour bar: the surface, its sphere, and the flat map.

    The flat map samples ``values`` through :func:`conformap.texture.flatten.flat_raster` (no seams or
    pole notches); the 3D panels are offscreen renders (:func:`render_surface`). Matplotlib
    lays the figure out and saves it trimmed to what it draws, so no label is cut at an edge.

    Parameters
    ----------
    V : (n, 3) float array, the surface
    F : (m, 3) int array
    S : (n, 3) float array, its sphere map (turned as the flat map should show it)
    values : (n,) float array, per vertex
    projection : {"latlong", "mollweide", "stereographic"}
    label : str
        The colour bar's title: the values' name and units.
    views : sequence of views
        Of the surface and the sphere (see :func:`render_surface`).
    size : (width, height) of each 3D panel in pixels
    title : str, optional
    path : str or path-like, optional
        Also write the image there as PNG (atomically).

    Returns
    -------
    img : (h, w, 3) uint8 array
    """
    import io as _io

    matplotlib = require("matplotlib", extra="render", feature="flat maps")
    matplotlib.use("Agg")
    plt = require("matplotlib.pyplot", extra="render", feature="flat maps")
    Normalize = require("matplotlib.colors", extra="render").Normalize

    from conformap.texture.flatten import flat_raster

    clim, cmap = colour_range(values)
    look = {"scalars": values, "scalar_name": label, "cmap": cmap, "clim": clim, "size": size, "scalar_bar": False}
    surface = render_surface(V, F, views=views, **look)
    sphere = render_surface(S, F, views=views, **look)
    flat, extent = flat_raster(S, F, values, projection, width=900)
    aspect = (extent[1] - extent[0]) / (extent[3] - extent[2])
    w, h = size
    fig = plt.figure(figsize=((2 * w + h * aspect) / 100 + 2.0, h / 100 + 0.6), dpi=100)
    # (a spacer column before the flat map holds its latitude label clear of the sphere's panel)
    grid = fig.add_gridspec(1, 5, width_ratios=[w / h, w / h, 0.22, aspect, 0.06], wspace=0.08)
    for k, (img, name) in enumerate(((surface, "surface"), (sphere, "conformal sphere"))):
        ax = fig.add_subplot(grid[0, k])
        ax.imshow(img)
        ax.set_title(name)
        ax.set_axis_off()
    ax = fig.add_subplot(grid[0, 3])
    ax.imshow(np.ma.masked_invalid(flat), extent=extent, cmap=cmap, vmin=clim[0], vmax=clim[1], interpolation="nearest")
    ax.set_title(f"flat map ({projection})")
    if projection == "latlong":
        ax.set_xticks(range(-180, 181, 90))
        ax.set_yticks(range(-90, 91, 45))
        ax.set_xlabel("longitude (degrees)")
        ax.set_ylabel("latitude (degrees)")
    else:
        ax.set_axis_off()
    bar = fig.colorbar(plt.cm.ScalarMappable(Normalize(*clim), cmap), cax=fig.add_subplot(grid[0, 4]))
    bar.set_label(label)
    if title:
        fig.suptitle(title)
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight", pad_inches=0.15, facecolor="white")
    plt.close(fig)
    from PIL import Image

    if path is not None:  # matplotlib's PNG as it is (decoding and encoding again gained nothing)
        from conformap.io.files import write_bytes

        write_bytes(Path(path), buf.getvalue(), what="PNG")
    return np.asarray(Image.open(_io.BytesIO(buf.getvalue())).convert("RGB"))
