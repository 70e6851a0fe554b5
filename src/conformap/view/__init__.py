"""A viewer in one HTML file: the surface morphing into its sphere (and flat map), in any browser.

The page draws one mesh with three.js (the copy in ``vendor/``, from npm, embedded through an
import map of ``data:`` URLs, so the file opens from disk with no network): its vertices move
from the surface (centred, scaled into the unit ball) to the sphere map and, where asked, to the
flat latitude/longitude map, each vertex with its texture coordinates and colours. Per-vertex
arrays travel as base64 of 16-bit quantised positions and texture coordinates (the bounding box's
65536th: far below a pixel or a texel), 32-bit faces and overlays, and the input vertex of each
seam copy (the vertices before the copies are the input's, in order), each gzipped. The page has orbit, pan,
zoom and reset, a slider, the texture or an overlay with a colour bar, wireframe and seam
toggles, and a click that names the vertex under the cursor with its latitude, longitude and
overlay values.
"""

from __future__ import annotations

import base64
import gzip
import html
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

__all__ = ["view_html", "viewer_page", "write_viewer", "report_lines", "vendor_files", "THREE_VERSION"]

VENDOR = Path(__file__).parent / "vendor"
#: gzip's level for the page's arrays: faces shrink to about a third, positions little.
GZIP_LEVEL = 6


def _version() -> str:
    for line in (VENDOR / "README.md").read_text().splitlines():
        if line.startswith("version: "):
            return line.removeprefix("version: ").strip()
    return "unknown"


#: The three.js release the page embeds (``vendor/README.md``; ``scripts/refresh_three.sh``).
THREE_VERSION = _version()


def vendor_files() -> dict[str, Path]:
    """The browser library's files by the module name the page imports them as."""
    return {
        "three": VENDOR / "three.module.min.js",
        "three/addons/controls/OrbitControls.js": VENDOR / "OrbitControls.js",
    }


def _b64(a: np.ndarray) -> str:
    """An array's bytes gzipped (the page's browser unpacks them with DecompressionStream), as base64."""
    return base64.b64encode(gzip.compress(np.ascontiguousarray(a).tobytes(), GZIP_LEVEL, mtime=0)).decode("ascii")


def _quantised(P: np.ndarray) -> dict:
    P = np.asarray(P, dtype=float)
    lo, hi = P.min(axis=0), P.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.round((P - lo) / span * 65535).astype("<u2")
    return {"q": _b64(q), "lo": lo.tolist(), "hi": (lo + span).tolist()}


def _copies(vertex_map: np.ndarray) -> int:
    """How many drawn vertices at the end are copies (the ones before are the input's, in order)."""
    own = vertex_map == np.arange(len(vertex_map))
    return int(len(vertex_map) - (np.argmin(own) if not own.all() else len(own)))


def _seam_edges(F: np.ndarray) -> np.ndarray:
    """The edges of the faces that only one face has: the seams of a split mesh (and a boundary)."""
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    unique, count = np.unique(E, axis=0, return_counts=True)
    return unique[count == 1]


def view_html(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    UV: np.ndarray | None = None,
    vertex_map: np.ndarray | None = None,
    image_png: bytes | None = None,
    texture_name: str = "texture",
    overlays: Mapping[str, np.ndarray] | None = None,
    flat: np.ndarray | None = None,
    shown: str | None = None,
    title: str = "conformap",
    summary: Sequence[str] = (),
    up: Sequence[float] = (0.0, 0.0, 1.0),
    front: Sequence[float] = (0.0, -1.0, 0.0),
    frame: np.ndarray | None = None,
    target: str = "sphere",
) -> str:
    """The viewer's page for a surface and its map.

    Parameters
    ----------
    V : (k, 3) float array
        The surface's vertices as drawn (a :class:`~conformap.texture.UVMesh`'s, seam copies
        included, or the input's).
    F : (m, 3) int array
    S : (k, 3) float array
        Each drawn vertex's point of the sphere (or of the disk, ``z = 0``).
    UV : (k, 2) float array, optional
        Texture coordinates of ``image_png``.
    vertex_map : (k,) int array, optional
        The input vertex of each drawn vertex (default: they are the input's); clicks name it.
    image_png : bytes, optional
        The texture, PNG.
    texture_name : str
        What the colour menu calls the texture.
    overlays : mapping of str to (k,) float arrays, optional
        Per drawn vertex values by label, each with a colour bar (:func:`conformap.render.colour_range`).
    flat : (k, 3) float array, optional
        A third state, the flat map, after the sphere.
    shown : str, optional
        The label of the overlay the page opens with (default: the texture, if any).
    title : str
    summary : sequence of str
        Lines under the title (the map's report).
    up, front : (3,) float
        The model's up axis and the side the first view looks at.
    frame : (3, 3) float array, optional
        The rotation ``S`` was turned by (the map's point is ``frame @ s``): a click gives the
        map's own coordinates (default: the identity).
    target : {"sphere", "disk", "plane"}
        What ``S`` lies on: a click gives latitude and longitude on the sphere, else ``(u, v)``.

    Returns
    -------
    str, the HTML page

    Examples
    --------
    >>> from conformap import gallery, sphere_map
    >>> V, F = gallery.icosphere(2)
    >>> page = view_html(V, F, sphere_map(V, F).S, overlays={"z": V[:, 2]})
    >>> page.startswith("<!DOCTYPE html>") and "https://" not in page.split("</style>")[1]
    True
    """
    from conformap.render import colour_range

    V, F, S = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64), np.asarray(S, dtype=float)
    vertex_map = np.arange(len(V)) if vertex_map is None else np.asarray(vertex_map)
    centre = 0.5 * (V.min(axis=0) + V.max(axis=0))
    radius = float(np.linalg.norm(V - centre, axis=1).max()) or 1.0
    states = {"surface": _quantised((V - centre) / radius), "sphere": _quantised(S)}
    if flat is not None:
        states["flat"] = _quantised(flat)
    layers = []
    for k, (label, values) in enumerate((overlays or {}).items()):
        values = np.asarray(values, dtype=float)
        (lo, hi), cmap = colour_range(values)
        layers.append({"name": f"overlay{k}", "label": label, "values": _b64(values.astype("<f4")),
                       "lo": lo, "hi": hi, "colormap": cmap})  # fmt: skip
    data = {
        "vertices": len(V),
        "input_vertices": int(vertex_map.max()) + 1,
        "states": states,
        "state_names": ["surface", target if target == "sphere" else f"{target} map", "flat map"][: len(states)],
        "frame": (np.eye(3) if frame is None else np.asarray(frame, dtype=float)).tolist(),
        "target": target,
        "faces": _b64(F.astype("<u4")),
        "copies": _b64(vertex_map[len(vertex_map) - _copies(vertex_map) :].astype("<u4")),
        "seams": _b64(_seam_edges(F).astype("<u4")),
        "overlays": layers,
        "uv": None if UV is None or image_png is None else _quantised(UV),
        "image": None if image_png is None else "data:image/png;base64," + base64.b64encode(image_png).decode(),
        "texture_name": texture_name,
        "shown": next((f"overlay{k}" for k, o in enumerate(layers) if o["label"] == shown), None),
        "up": [float(x) for x in up],
        "front": [float(x) for x in front],
    }
    imports = {
        name: "data:text/javascript;base64," + base64.b64encode(path.read_bytes()).decode()
        for name, path in vendor_files().items()
    }
    page = (Path(__file__).parent / "page.html").read_text()
    viewer = (Path(__file__).parent / "viewer.js").read_text()
    parts = {
        "__TITLE__": html.escape(title),
        "__SUMMARY__": "".join(f"<li>{html.escape(line)}</li>" for line in summary),
        "__IMPORTMAP__": json.dumps({"imports": imports}),
        "__DATA__": json.dumps(data).replace("</", "<\\/"),
        "__VIEWER__": viewer,
    }
    for key in ("__TITLE__", "__SUMMARY__", "__IMPORTMAP__", "__VIEWER__", "__DATA__"):
        page = page.replace(key, parts[key])
    return page


def report_lines(rep: Mapping) -> list[str]:
    """The lines of a map's report (:func:`conformap.job.map_report`'s dict) a page shows under its title."""
    d, options = rep["distortion"], rep.get("options") or {}
    how = rep.get("method", rep.get("target", "conformal"))
    lines = [f"{how} map" + (f", {options['quality']} preset" if options.get("quality") else "")]
    if options.get("balance"):
        lines[0] += f", balance {options['balance']}"
    if "angle_mean" in d:
        lines.append(f"angle error: mean {d['angle_mean']:.2f}, max {d['angle_max']:.1f} degrees")
    if "log_area_mean_abs" in d:
        lines.append(f"area: mean |log area ratio| {d['log_area_mean_abs']:.3f}")
    if "length_error" in d:
        lines.append(f"length: mean relative edge error {d['length_error']:.3f}")
    if "flipped" in d:
        lines.append(f"{d['flipped']} flipped triangles")
    return lines


#: The flat map's width and height in the viewer, beside the unit sphere.
FLAT_SIZE = (3.2, 1.6)


def viewer_page(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    uv=None,
    image: np.ndarray | None = None,
    image_png: bytes | None = None,
    texture_name: str = "grid",
    overlays: Mapping[str, np.ndarray] | None = None,
    shown: str | None = None,
    flat: bool = False,
    title: str = "conformap",
    summary: Sequence[str] = (),
    up: str = "z",
    target: str | None = None,
) -> str:
    """The page of a surface and its map, as ``conformap view`` writes it: coloured by the texture,
    the mean curvature, the map's angle and areal distortion (a sphere map's) and ``overlays``.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    S : (n, 3) float array
        The map: on the unit sphere, or a disk's or plane's ``(u, v, 0)``.
    uv : UVMesh, optional
        Texture coordinates (default: :func:`conformap.texture.texture_coordinates` of a sphere
        map, a disk's own coordinates).
    image : (h, w, 3) uint8 array, optional
        The texture (default: the latitude/longitude grid); or ``image_png``, its PNG bytes.
    texture_name : str
    overlays : mapping of str to (n,) float arrays, optional
        More per-vertex values to colour by, by label.
    shown : str, optional
        The label of the colouring the page opens with (default: the texture).
    flat : bool
        The slider goes on to the flat map (the texture coordinates laid out flat).
    title : str
    summary : sequence of str
        Lines under the title (:func:`report_lines`).
    up : {"x", "y", "z"}
        The model's up axis: the views stand it up and the sphere's north points along it.
    target : {"sphere", "disk", "plane"}, optional
        What the map lies on (default: the sphere, or the disk where ``S`` has ``z = 0``).

    Returns
    -------
    str, the HTML page

    Examples
    --------
    >>> from conformap import gallery, sphere_map
    >>> V, F = gallery.bumpy_sphere(2)
    >>> page = viewer_page(V, F, sphere_map(V, F).S, image_png=b"", shown="mean curvature")
    >>> '"label": "angle distortion (degrees)"' in page
    True
    """
    from conformap.linalg.laplacian import mean_curvature
    from conformap.mesh.distortion import vertex_distortion
    from conformap.mesh.projection import front_axis, up_rotation
    from conformap.texture import UVMesh, texture_coordinates

    V, F, S = np.asarray(V, dtype=float), np.asarray(F), np.asarray(S, dtype=float)
    disk = bool(np.allclose(S[:, 2], 0))
    if uv is None:
        uv = UVMesh(V, F, S[:, :2], np.arange(len(V))) if disk else texture_coordinates(V, F, S)
    layers = {"mean curvature": mean_curvature(V, F)}
    if not disk:
        d = vertex_distortion(V, S, F)
        layers.update({"angle distortion (degrees)": d["angle"], "areal distortion (log2)": d["areal"]})
    layers.update(overlays or {})
    if image_png is None:
        from conformap.texture import grid_texture
        from conformap.texture.export import png_bytes

        image_png = png_bytes(grid_texture() if image is None else image)
    R = up_rotation(up)
    return view_html(
        uv.V,
        uv.F,
        (S @ R)[uv.vertex_map],
        UV=uv.UV,
        vertex_map=uv.vertex_map,
        image_png=image_png or None,
        texture_name=texture_name,
        overlays={name: np.asarray(v, dtype=float)[uv.vertex_map] for name, v in layers.items()},
        flat=_flat(uv.UV, R) if flat and not disk else None,
        shown=shown,
        title=title,
        summary=summary,
        up=R.T @ np.array([0.0, 0.0, 1.0]),
        front=front_axis(up),
        frame=R,
        target=target or ("disk" if disk else "sphere"),
    )


def _flat(UV: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The flat latitude/longitude map in the model's frame, facing the front view."""
    w, h = FLAT_SIZE
    x, y = (UV[:, 0] - 0.5) * w, (UV[:, 1] - 0.5) * h
    # in the z-up frame the front view looks from -y: the map in the x-z plane, then turned back
    return np.c_[x, np.zeros_like(x), y] @ R


def write_viewer(path, V: np.ndarray, F: np.ndarray, S: np.ndarray | None = None, **kw) -> Path:
    """Write :func:`viewer_page` of a surface to ``path`` (all of it, or nothing); without ``S``,
    the surface's sphere map (:func:`conformap.sphere_map`) first.

    Parameters
    ----------
    path : str or path-like, the ``.html`` file
    V, F : the surface
    S : (n, 3) float array, optional, its map
    **kw : :func:`viewer_page`'s options

    Returns
    -------
    pathlib.Path
    """
    from conformap.io.files import write_bytes

    if S is None:
        from conformap.maps.sphere import sphere_map

        m = sphere_map(V, F)
        S = m.S
        kw.setdefault("summary", report_lines({**m.to_dict(), "distortion": m.distortion()}))
    return write_bytes(path, viewer_page(V, F, S, **kw).encode("utf-8"), what="HTML")
