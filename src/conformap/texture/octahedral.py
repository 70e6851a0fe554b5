"""The octahedral layout: the sphere onto one square image, without pole fans.

A point ``p`` of the unit sphere goes to the octahedron ``p / |p|_1``; its upper half (``z >= 0``)
is the diamond ``|a| + |b| <= 1`` of the square ``[-1, 1]^2`` (the north pole at the centre), its
lower half is folded out to the four corners (the south pole at all four). The texel density
varies by a small factor over the sphere, not without bound as latitude and longitude do at the
poles.

The square's edges are seams: across the edge ``a = 1`` the picture goes on turned by 180 degrees
about the edge's midpoint (so copies of the square, each turned half a turn from its neighbour,
tile the plane and the layout is continuous on it). A triangle across an edge is drawn on the
copy beside the square, with seam copies of its vertices as the latitude/longitude layout's date
line has. To draw it, the image is the square with a border ``b`` (a share of its side on each
edge, as wide as the triangles reach out: :attr:`conformap.texture.UVMesh.border`) holding those
neighbouring copies: a texture coordinate ``t`` of the image is ``(q + b) / (1 + 2 b)``,
``q = (a + 1) / 2`` in the square.

The four points at the middle of the square's edges (the equator's points on the ``x`` and ``y``
axes) are where the layout is not smooth; a triangle with one of them strictly inside is drawn
with a kink its straight image cannot follow (counted as ``pole_inside``, as a latitude/longitude
pole inside a triangle is).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "BORDER_STEP",
    "octahedral_uv",
    "octahedral_points",
    "image_uv",
    "square_uv",
    "octahedral_coordinates",
    "OctahedralCoordinates",
    "tiled",
    "singular_faces",
]

#: The border of the image around the square (a share of the square's side on each edge) is the
#: least multiple of this that holds every triangle.
BORDER_STEP = 1.0 / 64.0
#: How much a corner's distance in the image weighs against its segment's miss of the arc (1 -
#: cosine) in choosing its copy: only to break ties where the sphere cannot (at the south pole).
NEAR_WEIGHT = 1e-6
#: Two texture coordinates nearer than this are one seam copy.
UV_ROUND = 12

# The square's eight neighbours in q = (a + 1) / 2: q -> R q + s (half turns about the edges'
# midpoints, and translations to the diagonal copies), the square itself first.
_TILES = (
    (1, 0.0, 0.0),
    (-1, 2.0, 1.0),
    (-1, 1.0, 2.0),
    (-1, 0.0, 1.0),
    (-1, 1.0, 0.0),
    (1, 1.0, 1.0),
    (1, -1.0, 1.0),
    (1, 1.0, -1.0),
    (1, -1.0, -1.0),
)


def _tile(q: np.ndarray, k: int) -> np.ndarray:
    sign, su, sv = _TILES[k]
    return sign * q + np.array([su, sv])


def octahedral_uv(S: np.ndarray) -> np.ndarray:
    """Coordinates in the square ``[0, 1]^2`` of points on the unit sphere, octahedral layout.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors

    Returns
    -------
    q : (n, 2) float array in ``[0, 1]^2``: the north pole at the centre, the south pole at the
        corners (an image's coordinates: :func:`image_uv`)

    Examples
    --------
    >>> octahedral_uv(np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 0, -1.0]])).tolist()
    [[0.5, 0.5], [1.0, 0.5], [1.0, 1.0]]
    """
    S = np.asarray(S, dtype=float)
    p = S / np.maximum(np.abs(S).sum(axis=1, keepdims=True), np.finfo(float).tiny)
    a, b = p[:, 0].copy(), p[:, 1].copy()
    low = p[:, 2] < 0
    sa, sb = np.where(a[low] < 0, -1.0, 1.0), np.where(b[low] < 0, -1.0, 1.0)
    a[low], b[low] = (1 - np.abs(p[low, 1])) * sa, (1 - np.abs(p[low, 0])) * sb
    return np.stack([a, b], axis=1) * 0.5 + 0.5


def image_uv(q: np.ndarray, border: float) -> np.ndarray:
    """Image coordinates of square coordinates ``q`` (the square inside a ``border``)."""
    return (np.asarray(q, dtype=float) + border) / (1 + 2 * border)


def square_uv(UV: np.ndarray, border: float) -> np.ndarray:
    """Square coordinates of image coordinates, the inverse of :func:`image_uv`."""
    return np.asarray(UV, dtype=float) * (1 + 2 * border) - border


def octahedral_points(q: np.ndarray) -> np.ndarray:
    """The points of the unit sphere at square coordinates (those of the neighbouring copies: the
    points they show), the inverse of :func:`octahedral_uv`.

    Parameters
    ----------
    q : (n, 2) float array, within one side of the square

    Returns
    -------
    S : (n, 3) float array of unit vectors
    """
    q = _folded(q)
    a, b = 2 * q[:, 0] - 1, 2 * q[:, 1] - 1
    z = 1 - np.abs(a) - np.abs(b)
    low = z < 0
    x, y = a.copy(), b.copy()
    x[low] = (1 - np.abs(b[low])) * np.where(a[low] < 0, -1.0, 1.0)
    y[low] = (1 - np.abs(a[low])) * np.where(b[low] < 0, -1.0, 1.0)
    P = np.stack([x, y, z], axis=1)
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def _folded(q: np.ndarray) -> np.ndarray:
    """Points of the neighbouring copies (``q`` within one side of the square) taken into it."""
    q = np.array(q, dtype=float)
    col = np.clip(np.floor(q[:, 0]), -1, 1).astype(int)
    row = np.clip(np.floor(q[:, 1]), -1, 1).astype(int)
    col[q[:, 0] == 1.0], row[q[:, 1] == 1.0] = 0, 0
    inverse = {(1, 0): 1, (0, 1): 2, (-1, 0): 3, (0, -1): 4, (1, 1): 8, (-1, 1): 7, (1, -1): 6, (-1, -1): 5}
    for (c, r), k in inverse.items():
        at = (col == c) & (row == r)
        q[at] = _tile(q[at], k)
    return q


class OctahedralCoordinates(NamedTuple):
    """Texture coordinates in the octahedral layout.

    Attributes
    ----------
    F : (m, 3) int array, the faces into the output vertices
    UV : (k, 2) float array, image coordinates
    vertex_map : (k,) int array, the input vertex of each output vertex (the first ``n`` its own)
    seam_faces : int, triangles given seam copies
    singular : int, triangles around a singular point (:func:`singular_faces`)
    border : float, the image's border: the least multiple of :data:`BORDER_STEP` holding every triangle
    """

    F: np.ndarray
    UV: np.ndarray
    vertex_map: np.ndarray
    seam_faces: int
    singular: int
    border: float


def octahedral_coordinates(F: np.ndarray, S: np.ndarray) -> OctahedralCoordinates:
    """Per-corner texture coordinates of a sphere map in the octahedral layout, split at the seams
    (:func:`conformap.texture.texture_coordinates` makes its :class:`~conformap.texture.UVMesh`).

    A triangle across faces of the octahedron has its corners taken to the copies of the square
    (of nine) where the segment from its corner farthest from the square's edges follows the edge
    on the sphere (its midpoint nearest the arc's; ties: the nearest copy), then to the copy that
    puts most of it inside the square; a corner whose coordinates are not its vertex's own gets a
    seam copy of the vertex (shared by the triangles that need the same one).

    Parameters
    ----------
    F : (m, 3) int array
    S : (n, 3) float array, a map to the unit sphere

    Returns
    -------
    OctahedralCoordinates

    Examples
    --------
    >>> from conformap import gallery, sphere_map
    >>> V, F = gallery.icosphere(3)
    >>> c = octahedral_coordinates(F, sphere_map(V, F).S)
    >>> bool(((c.UV >= 0) & (c.UV <= 1)).all()), bool((c.vertex_map[c.F] == F).all())
    (True, True)
    """
    F, S = np.asarray(F, dtype=np.int64), np.asarray(S, dtype=float)
    Q = octahedral_uv(S)
    corners = Q[F]  # (m, 3, 2)
    uu = corners.copy()
    # A triangle within one face of the octahedron is drawn as it is; one across faces takes, for
    # each corner, the copy of the square (of nine) where the segment from a reference corner
    # follows the edge on the sphere: its midpoint, taken to the sphere, nearest the arc's.
    octant = (S[F] >= 0) @ np.array([1, 2, 4])
    across = np.flatnonzero((octant != octant[:, :1]).any(axis=1))
    c = corners[across]
    # the reference: the corner farthest from the square's edges (a corner on a seam or at a
    # singular point would leave its copies a tie)
    ref = np.argmax(np.minimum(c, 1 - c).min(axis=2), axis=1)
    c0 = np.take_along_axis(c, ref[:, None, None], axis=1)  # (j, 1, 2)
    images = np.stack([_tile(c, k) for k in range(len(_TILES))], axis=0)  # (9, j, 3, 2)
    mid = octahedral_points(((images + c0[None]) / 2).reshape(-1, 2)).reshape(images.shape[:3] + (3,))
    S0 = np.take_along_axis(S[F[across]], ref[:, None, None], axis=1)
    arc = S[F[across]] + S0
    arc /= np.maximum(np.linalg.norm(arc, axis=2, keepdims=True), np.finfo(float).tiny)
    miss = 1.0 - np.einsum("kmcd,mcd->kmc", mid, arc)  # (9, j, 3)
    # (the four corners are one point, the south pole: there the nearest copy in the image)
    nearest = np.argmin(miss + NEAR_WEIGHT * np.linalg.norm(images - c0[None], axis=3), axis=0)  # (j, 3)
    uu[across] = np.take_along_axis(images, nearest[None, ..., None], axis=0)[0]
    # each triangle then on the copy that puts most of it inside the square
    outside = np.stack([_excess(_tile(uu, k)) for k in range(len(_TILES))], axis=0)  # (9, m)
    best = np.argmin(outside, axis=0)
    for k in range(1, len(_TILES)):
        moved = best == k
        uu[moved] = _tile(uu[moved], k)
    own = np.abs(uu - corners).max(axis=2) <= 10.0**-UV_ROUND
    border = BORDER_STEP * max(1.0, float(np.ceil(outside.min(axis=0).max(initial=0.0) / BORDER_STEP)))
    new_F, UV, vertex_map = _split(F, image_uv(Q, border), image_uv(uu, border), own)
    singular = len(singular_faces(S, F))
    return OctahedralCoordinates(new_F, UV, vertex_map, int(np.sum(~own.all(axis=1))), singular, border)


def _excess(uu: np.ndarray) -> np.ndarray:
    """How far each triangle's corners reach outside the unit square (the largest)."""
    return np.maximum(np.maximum(-uu, uu - 1).max(axis=(1, 2)), 0.0)


def _split(F: np.ndarray, UV: np.ndarray, corner_uv: np.ndarray, own: np.ndarray):
    """Faces, coordinates and input vertices with a copy per (vertex, coordinates) not its own."""
    n = len(UV)
    f, k = np.nonzero(~own)
    new_F = F.copy()
    if not len(f):
        return new_F, UV, np.arange(n)
    key = np.column_stack([F[f, k], np.round(corner_uv[f, k], UV_ROUND)])
    unique, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    new_F[f, k] = n + inverse.ravel()
    extra = corner_uv[f, k][first]
    return new_F, np.vstack([UV, extra]), np.concatenate([np.arange(n), unique[:, 0].astype(np.int64)])


def tiled(UV: np.ndarray, F: np.ndarray, border: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The triangles that reach the image's border drawn again on the neighbouring copies of the
    square, so that rasterising them fills the border with what the square shows there.

    Parameters
    ----------
    UV : (k, 2) float array of image coordinates
    F : (m, 3) int array
    border : float, the image's border (:attr:`conformap.texture.UVMesh.border`)

    Returns
    -------
    UV2 : (k2, 2) float array
    F2 : (m2, 3) int array, ``F`` first
    face : (m2,) int array, the face of ``F`` each row of ``F2`` is
    """
    UV, F = np.asarray(UV, dtype=float), np.asarray(F, dtype=np.int64)
    reach = border + 1e-9
    out_uv, out_f, out_face = [UV], [F], [np.arange(len(F))]
    q = square_uv(UV, border)
    for k in range(1, len(_TILES)):
        corners = _tile(q[F], k)
        near = (corners.max(axis=1) >= -reach).all(axis=1) & (corners.min(axis=1) <= 1 + reach).all(axis=1)
        faces = np.flatnonzero(near)
        out_uv.append(image_uv(corners[faces].reshape(-1, 2), border))
        out_f.append(sum(len(u) for u in out_uv[:-1]) + np.arange(3 * len(faces)).reshape(-1, 3))
        out_face.append(faces)
    return np.vstack(out_uv), np.vstack(out_f), np.concatenate(out_face)


#: The layout's singular points: the equator's points on the x and y axes.
SINGULAR = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])


def singular_faces(S: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The triangles of a sphere map with a singular point of the layout (:data:`SINGULAR`)
    inside or on an edge: their straight images in the layout are not the sphere's.

    Parameters
    ----------
    S : (n, 3) float array, the map
    F : (m, 3) int array

    Returns
    -------
    (j,) int array of face indices
    """
    C = np.asarray(S, dtype=float)[F]  # (m, 3, 3)
    side = np.stack([np.cross(C[:, i], C[:, (i + 1) % 3]) @ SINGULAR.T for i in range(3)], axis=1)  # (m, 3, 4)
    return np.flatnonzero((side >= 0).all(axis=1).any(axis=1))
