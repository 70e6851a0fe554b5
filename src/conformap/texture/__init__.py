"""Texture coordinates from a sphere map, with the seam and the poles handled (paper section 4).

Longitude goes to ``u`` and latitude to ``v``: ``u = lon / (2 pi) mod 1`` and
``v = (lat + pi / 2) / pi``, so a latitude/longitude image (an equirectangular
picture of the earth, a grid) wraps the sphere once. Two places need care:

* **The date line.** A triangle whose corners straddle ``u = 0 = 1`` would
  interpolate across the whole image. Its corners on the small-``u`` side get
  copies of their vertices with ``u + 1`` (textures repeat, so the copy shows the
  same pixels), and no output triangle spans more than half the image.
* **The poles.** At a pole the longitude is undefined; a vertex there gets, in
  each triangle around it, a copy whose ``u`` is that of the opposite edge's
  midpoint, so the pole's fan shows the image's top (or bottom) row without
  smearing. A pole strictly inside a triangle cannot be drawn by any latitude/
  longitude texture without cutting the triangle; such triangles are counted
  (put the poles at vertices, e.g. ``sphere_map(..., north=v)``, to have none).

Every output vertex is a copy of an input vertex; :attr:`UVMesh.vertex_map`
says which, so per-vertex data of the input carry over with ``data[vertex_map]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from conformap.mesh.projection import spherical_coordinates

__all__ = [
    "LAYOUTS",
    "UVMesh",
    "spherical_uv",
    "texture_coordinates",
    "affine_uv",
    "checkerboard",
    "grid_texture",
    "photo_texture",
    "sample_texture",
    "octahedral_image",
    "load_image",
]

#: Points with ``1 - |z|`` below this count as a pole (about 1.4e-6 radians of latitude).
POLE_EPS = 1e-12
#: A corner whose unwrapped u differs from its vertex's by more than this needs its own copy.
UV_EPS = 1e-12


@dataclass
class UVMesh:
    """A mesh with per-vertex texture coordinates, split along the seam.

    Attributes
    ----------
    V : (k, 3) float array
        Output vertex positions (copies of input vertices).
    F : (m, 3) int array
        Faces into ``V``, one per input face, in the input's order.
    UV : (k, 2) float array
        Texture coordinates; ``u`` may exceed 1 on seam copies (textures repeat).
    vertex_map : (k,) int array
        Input vertex of each output vertex; the first ``n`` are the input's own, in order.
    seam_faces : int
        Triangles that crossed the date line and were given seam copies.
    pole_faces : int
        Triangles around a pole vertex that were given pole copies.
    pole_inside : int
        Triangles with a pole strictly inside; each shows a single column of the
        image (no latitude/longitude texture can draw them without cutting them). In the
        octahedral layout: triangles around one of its four singular points.
    layout : str
        ``"latlong"`` or ``"octahedral"`` (:mod:`conformap.texture.octahedral`), the image's layout.
    border : float
        The octahedral image's border around its square, a share of the square's side (0 for latlong).
    """

    V: np.ndarray
    F: np.ndarray
    UV: np.ndarray
    vertex_map: np.ndarray
    seam_faces: int = 0
    pole_faces: int = 0
    pole_inside: int = 0
    layout: str = "latlong"
    border: float = 0.0

    def u_span(self) -> np.ndarray:
        """Per-face spread of ``u`` (max - min), ``(m,)``."""
        u = self.UV[self.F, 0]
        return u.max(axis=1) - u.min(axis=1)


def spherical_uv(S: np.ndarray) -> np.ndarray:
    """Texture coordinates of points on the unit sphere, before any seam handling.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors

    Returns
    -------
    UV : (n, 2) float array in [0, 1)^2 (``v`` in [0, 1]); ``v = 1`` at the north pole

    Examples
    --------
    >>> spherical_uv(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])).round(6).tolist()
    [[0.0, 0.5], [0.25, 0.5], [0.0, 1.0]]
    """
    lon, lat = spherical_coordinates(S)
    u = np.mod(lon / (2 * np.pi), 1.0)
    u[u >= 1.0] = 0.0  # mod can round to 1.0 for tiny negatives
    return np.stack([u, (lat + np.pi / 2) / np.pi], axis=1)


def _wrap(d: np.ndarray) -> np.ndarray:
    """Differences of ``u`` brought into [-0.5, 0.5)."""
    return (d + 0.5) % 1.0 - 0.5


#: The layouts of the sphere on an image :func:`texture_coordinates` makes.
LAYOUTS = ("latlong", "octahedral")


def texture_coordinates(V: np.ndarray, F: np.ndarray, S: np.ndarray, layout: str = "latlong") -> UVMesh:
    """Per-corner texture coordinates of a sphere map, split at the date line and the poles.

    Parameters
    ----------
    V : (n, 3) float array, the input surface
    F : (m, 3) int array
    S : (n, 3) float array, its map to the unit sphere
    layout : {"latlong", "octahedral"}
        Latitude and longitude (this module), or one square without pole fans
        (:func:`conformap.texture.octahedral.octahedral_coordinates`).

    Returns
    -------
    UVMesh

    Examples
    --------
    >>> from conformap import gallery, sphere_map
    >>> V, F = gallery.icosphere(3)
    >>> t = texture_coordinates(V, F, sphere_map(V, F, north=0).S)
    >>> bool(t.u_span().max() <= 0.5), t.pole_inside, bool((t.V == V[t.vertex_map]).all())
    (True, 0, True)
    """
    if layout == "octahedral":
        from conformap.texture.octahedral import octahedral_coordinates

        c = octahedral_coordinates(F, S)
        V = np.asarray(V, dtype=float)[c.vertex_map]
        return UVMesh(V, c.F, c.UV, c.vertex_map, c.seam_faces, 0, c.singular, "octahedral", c.border)
    if layout != "latlong":
        raise ValueError(f"unknown layout {layout!r}: choose from {', '.join(LAYOUTS)}")
    V = np.asarray(V, dtype=float)
    F = np.asarray(F)
    S = np.asarray(S, dtype=float)
    UV = spherical_uv(S)
    u, v = UV[F, 0], UV[F, 1]  # (m, 3) per corner
    at_pole = 1.0 - np.abs(S[:, 2]) < POLE_EPS
    pole_corner = at_pole[F]
    # Unwrap each face's u about a reference corner that is not a pole.
    ref = np.argmin(pole_corner, axis=1)
    u_ref = u[np.arange(len(F)), ref]
    uu = u_ref[:, None] + _wrap(u - u_ref[:, None])
    # A pole inside: the wrapped u turns by a whole circle around the triangle.
    turn = sum(_wrap(np.roll(u, -1, axis=1) - u).T)
    inside = (np.abs(turn) > 0.5) & ~pole_corner.any(axis=1)
    # A triangle with a pole inside shows one column of the image (its centroid's u):
    # no latitude/longitude texture can do better without cutting it.
    for f in np.flatnonzero(inside):
        c = S[F[f]].sum(axis=0)
        uu[f] = np.mod(np.arctan2(c[1], c[0]) / (2 * np.pi), 1.0)
    # Pole corners take the u of the midpoint of the opposite edge.
    pf = np.flatnonzero(pole_corner.any(axis=1))
    for f in pf:
        others = ~pole_corner[f]
        fill = uu[f, others].mean() if others.any() else 0.5
        uu[f, pole_corner[f]] = fill
    shift = np.floor(uu.min(axis=1))  # bring each face into u >= 0
    uu -= shift[:, None]
    differs = np.abs(uu - u) > UV_EPS
    new_F, UV_out, vertex_map = _split_corners(F, UV, u, uu, v, differs, pole_corner, inside)
    seam = int(np.sum(np.any(differs & ~pole_corner, axis=1) & ~inside))
    return UVMesh(
        V=V[vertex_map],
        F=new_F,
        UV=UV_out,
        vertex_map=vertex_map,
        seam_faces=seam,
        pole_faces=int(pf.size),
        pole_inside=int(np.sum(inside)),
    )


def _split_corners(F, UV, u, uu, v, differs, pole_corner, inside):
    """Give each corner whose u differs from its vertex's a copy of the vertex.

    Seam copies are shared by all faces needing the same shift; pole copies (and the corners
    of a face with a pole inside) are per face, except that a pole vertex's first face keeps
    the vertex itself, so none is left unused. Returns the new faces, the uv of every output
    vertex and the input vertex of each.
    """
    n = len(UV)
    new_F = F.copy()
    extra_uv: list[tuple[float, float]] = []
    extra_src: list[int] = []
    key_to_index: dict[tuple, int] = {}
    UV = UV.copy()
    claimed = np.zeros(n, dtype=bool)  # pole vertices whose own u was given to their first face
    for f, k in zip(*np.nonzero(differs), strict=True):
        src = int(F[f, k])
        per_face = pole_corner[f, k] or inside[f]
        if per_face and not claimed[src] and pole_corner[f, k]:
            claimed[src] = True
            UV[src, 0] = uu[f, k]
            continue
        key = (src, int(f)) if per_face else (src, round(float(uu[f, k] - u[f, k])))
        idx = key_to_index.get(key)
        if idx is None:
            idx = n + len(extra_src)
            key_to_index[key] = idx
            extra_src.append(src)
            extra_uv.append((float(uu[f, k]), float(v[f, k])))
        new_F[f, k] = idx
    vertex_map = np.concatenate([np.arange(n), np.asarray(extra_src, dtype=int)])
    return new_F, np.vstack([UV, np.asarray(extra_uv, dtype=float).reshape(-1, 2)]), vertex_map


def affine_uv(
    UV: np.ndarray,
    *,
    scale: float | tuple[float, float] = 1.0,
    rotate: float = 0.0,
    shift: tuple[float, float] = (0, 0),
) -> np.ndarray:
    """An affine change of the texture (paper, Figure 7): scale, rotate (degrees) about the centre, then shift.

    Parameters
    ----------
    UV : (k, 2) float array
    scale : float or (su, sv)
        Values above 1 repeat the image more often (it looks smaller on the surface).
    rotate : float
        Degrees, counter-clockwise in the image, about ``(0.5, 0.5)``.
    shift : (du, dv)

    Returns
    -------
    UV2 : (k, 2) float array

    Examples
    --------
    >>> affine_uv(np.array([[1.0, 0.5]]), rotate=90).round(12).tolist()
    [[0.5, 1.0]]
    >>> affine_uv(np.array([[0.75, 0.5]]), scale=2, shift=(0.1, 0)).round(12).tolist()
    [[1.1, 0.5]]
    """
    s = np.broadcast_to(np.asarray(scale, dtype=float), (2,))
    t = np.radians(rotate)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    c = np.array([0.5, 0.5])
    return ((np.asarray(UV, dtype=float) - c) * s) @ R.T + c + np.asarray(shift, dtype=float)


def checkerboard(size: int = 512, squares: tuple[int, int] = (16, 8)) -> np.ndarray:
    """A checkerboard image, ``squares`` across (u) and down (v).

    Returns
    -------
    img : (size // 2, size, 3) uint8 array (2:1, like a latitude/longitude map)
    """
    h, w = size // 2, size
    yy, xx = np.mgrid[0:h, 0:w]
    on = ((xx * squares[0] // w) + (yy * squares[1] // h)) % 2 == 0
    img = np.where(on[..., None], np.array([235, 235, 235]), np.array([40, 70, 160])).astype(np.uint8)
    return img


def grid_texture(size: int = 1024, lon_step: float = 15.0, lat_step: float = 15.0, width: int = 2) -> np.ndarray:
    """Latitude/longitude grid lines (every ``lon_step`` / ``lat_step`` degrees) on white.

    The equator and prime meridian are red, the other lines dark blue.

    Returns
    -------
    img : (size // 2, size, 3) uint8 array
    """
    h, w = size // 2, size
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    lon_px = [round(x / 360.0 * w) % w for x in np.arange(0, 360, lon_step)]
    lat_px = [round((90 - y) / 180.0 * h) for y in np.arange(-90 + lat_step, 90, lat_step)]
    for x in lon_px:
        img[:, max(x - width // 2, 0) : x + (width + 1) // 2] = (30, 40, 120)
    for y in lat_px:
        img[max(y - width // 2, 0) : y + (width + 1) // 2, :] = (30, 40, 120)
    img[h // 2 - width // 2 : h // 2 + (width + 1) // 2, :] = (200, 30, 30)
    img[:, : (width + 1) // 2] = (200, 30, 30)
    img[:, w - width // 2 :] = (200, 30, 30)
    return img


def photo_texture() -> np.ndarray:
    """A real photograph shipped with matplotlib (Grace Hopper, U.S. Navy, public domain).

    Needs the ``render`` extra (matplotlib); nothing is downloaded.

    Returns
    -------
    img : (h, w, 3) uint8 array
    """
    from conformap._optional import require

    cbook = require("matplotlib.cbook", extra="render")
    image = require("PIL.Image", extra="render")
    with cbook.get_sample_data("grace_hopper.jpg") as fh:
        return np.asarray(image.open(fh).convert("RGB"))


def sample_texture(img: np.ndarray, UV: np.ndarray) -> np.ndarray:
    """Colours of an image at texture coordinates (nearest pixel, repeating), e.g. per vertex.

    Parameters
    ----------
    img : (h, w, 3) uint8 array; row 0 is the top (``v = 1``)
    UV : (k, 2) float array

    Returns
    -------
    rgb : (k, 3) uint8 array
    """
    h, w = img.shape[:2]
    x = np.floor(np.mod(UV[:, 0], 1.0) * w).astype(int) % w
    y = np.clip(np.floor((1.0 - np.mod(UV[:, 1], 1.0 + UV_EPS)) * h).astype(int), 0, h - 1)  # (v = 1 is the top row)
    return img[y, x, :3]


def octahedral_image(image: np.ndarray, border: float, side: int | None = None) -> np.ndarray:
    """A latitude/longitude image (an equirectangular picture, a grid) redrawn in the octahedral
    layout with a ``border`` (nearest pixel, as :func:`conformap.texture.sample_texture`).

    Parameters
    ----------
    image : (h, w, 3) uint8 array
    border : float, the image's border (:attr:`conformap.texture.UVMesh.border`)
    side : int, optional
        The square image's side in pixels (default: as many pixels as ``image`` has).

    Returns
    -------
    img : (side, side, 3) uint8 array
    """
    from conformap.texture.octahedral import octahedral_points, square_uv

    image = np.asarray(image)
    side = int(side or round(np.sqrt(image.shape[0] * image.shape[1])))
    c = (np.arange(side) + 0.5) / side
    u, v = np.meshgrid(c, 1.0 - c)
    S = octahedral_points(square_uv(np.stack([u.ravel(), v.ravel()], axis=1), border))
    return sample_texture(image, spherical_uv(S)).reshape(side, side, -1)


def load_image(path) -> np.ndarray:
    """Read a PNG or JPEG (anything Pillow reads) as an RGB uint8 array.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    img : (h, w, 3) uint8 array

    Raises
    ------
    ImageReadError
        Missing file, or not an image.
    """
    from conformap._exceptions import ImageReadError
    from conformap._optional import require

    image = require("PIL.Image", extra="texture", package="pillow", feature="reading texture images")
    try:
        with image.open(path) as im:
            img = np.asarray(im.convert("RGB"))
    except FileNotFoundError:
        raise ImageReadError(f"{path}: no such file") from None
    except Exception as exc:
        raise ImageReadError(f"{path}: not a readable image ({type(exc).__name__}: {exc})") from None
    if img.shape[0] < 1 or img.shape[1] < 1:
        raise ImageReadError(f"{path}: empty image")
    return img
