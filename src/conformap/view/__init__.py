"""A viewer in one HTML file: the surface morphing into its sphere (and flat map), in any browser.

The page draws one mesh with three.js (the copy in ``vendor/``, from npm, embedded through an
import map of ``data:`` URLs, so the file opens from disk with no network): its vertices move
from the surface (centred, scaled into the unit ball) to the sphere map and, where asked, to the
flat latitude/longitude map, each vertex with its texture coordinates and colours. Per-vertex
arrays travel as base64 of 16-bit quantised positions and texture coordinates (the bounding box's
65536th: far below a pixel or a texel), 32-bit faces and overlays, and the input vertex of each
seam copy (the vertices before the copies are the input's, in order). The page has orbit, pan,
zoom and reset, a slider, the texture or an overlay with a colour bar, wireframe and seam
toggles, and a click that names the vertex under the cursor with its latitude, longitude and
overlay values.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

__all__ = ["view_html", "vendor_files", "THREE_VERSION"]

VENDOR = Path(__file__).parent / "vendor"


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
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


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
        "state_names": list(states),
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
