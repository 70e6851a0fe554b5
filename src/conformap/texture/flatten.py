"""Flat maps of a sphere map: the surface drawn in the plane through a map projection (paper Figure 4).

Three projections of the conformal sphere, each a function of the sphere's points:

``"latlong"``
    Equirectangular: longitude and latitude in degrees, ``x`` in [-180, 180], ``y`` in [-90, 90]
    (the paper's flat map; neither conformal nor equal-area near the poles).
``"mollweide"``
    Equal-area, in an ellipse of semi-axes ``2 sqrt 2`` and ``sqrt 2``: areas on the sphere
    keep their shares (how much of the sphere a region takes is what the eye compares).
``"stereographic"``
    Conformal, from the south pole onto the plane ``z = 0``: the north hemisphere inside the unit
    circle, angles kept; the far side runs off to infinity (images show out to
    :data:`STEREO_EXTENT`).

:func:`flat_mesh` projects the vertices into a mesh with ``z = 0`` for other tools; the two
projections with a date line split it there (as :func:`conformap.texture.texture_coordinates`,
whose ``vertex_map`` comes back), stereographic keeps the vertex order exactly and drops the few
triangles around the projection point. :func:`flat_raster` samples per-vertex values on a pixel
grid by locating each pixel's point on the sphere, so images have no seams or pole notches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from conformap.mesh.projection import inverse_stereographic, rotation_to_south

__all__ = [
    "PROJECTIONS",
    "FlatMesh",
    "project",
    "unproject",
    "flat_mesh",
    "flat_raster",
    "pole_rotation",
]

PROJECTIONS = ("latlong", "mollweide", "stereographic")
#: Stereographic images show the plane out to this radius: the sphere down to latitude -45 degrees.
STEREO_EXTENT = float(np.tan(np.radians(67.5)))
#: Nearest vertices whose triangles :func:`flat_raster` searches for each pixel's point.
NEAREST = 4
#: Newton steps for Mollweide's auxiliary angle (quadratic convergence: 1e-15 after about 8).
MOLLWEIDE_STEPS = 30


@dataclass
class FlatMesh:
    """A flat map as a mesh in the plane ``z = 0``.

    Attributes
    ----------
    V : (k, 3) float array
        Projected points, ``z = 0``.
    F : (f, 3) int array
        Faces into ``V``.
    vertex_map : (k,) int array
        Input vertex of each output vertex; the first ``n`` are the input's own, in order.
    faces : (f,) int array
        Input face of each output face.
    projection : str
    """

    V: np.ndarray
    F: np.ndarray
    vertex_map: np.ndarray
    faces: np.ndarray
    projection: str


def _check(projection: str) -> None:
    from conformap._exceptions import OptionError

    if projection not in PROJECTIONS:
        raise OptionError(f"unknown projection {projection!r}; choose one of {', '.join(PROJECTIONS)}")


def pole_rotation(S: np.ndarray, vertex: int) -> np.ndarray:
    """The rotation (Rodrigues, the shortest) taking vertex ``vertex``'s image to the north pole.

    Returns
    -------
    R : (3, 3) float array, apply as ``S @ R.T``
    """
    c = np.asarray(S[vertex], dtype=float)
    return rotation_to_south(-c / np.linalg.norm(c))


def _lonlat(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lon = np.arctan2(S[:, 1], S[:, 0])
    lat = np.arcsin(np.clip(S[:, 2], -1.0, 1.0))
    return lon, lat


def _mollweide_theta(lat: np.ndarray) -> np.ndarray:
    """Mollweide's auxiliary angle: ``2 t + sin 2t = pi sin(lat)``, by Newton from ``t = lat``."""
    t = np.array(lat, dtype=float)
    target = np.pi * np.sin(lat)
    for _ in range(MOLLWEIDE_STEPS):
        d = 2.0 + 2.0 * np.cos(2.0 * t)
        step = np.where(d > 1e-12, (2.0 * t + np.sin(2.0 * t) - target) / np.maximum(d, 1e-12), 0.0)
        t -= step
        if np.all(np.abs(step) < 1e-15):
            break
    return np.where(np.abs(lat) >= np.pi / 2, np.sign(lat) * np.pi / 2, t)


def project(S: np.ndarray, projection: str = "latlong") -> np.ndarray:
    """Points of the unit sphere in the plane of ``projection``.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    projection : {"latlong", "mollweide", "stereographic"}

    Returns
    -------
    XY : (n, 2) float array (latlong in degrees)

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    >>> project(S, "latlong").round(6).tolist()
    [[0.0, 0.0], [0.0, 90.0]]
    >>> project(S, "stereographic").round(6).tolist()
    [[1.0, 0.0], [0.0, 0.0]]
    >>> bool(np.allclose(unproject(project(S, "mollweide"), "mollweide"), S))
    True
    """
    _check(projection)
    S = np.asarray(S, dtype=float)
    if projection == "stereographic":
        with np.errstate(divide="ignore", invalid="ignore"):  # the south pole goes to infinity
            return S[:, :2] / (1.0 + S[:, 2])[:, None]
    lon, lat = _lonlat(S)
    if projection == "latlong":
        return np.degrees(np.stack([lon, lat], axis=1))
    t = _mollweide_theta(lat)
    return np.stack([2.0 * np.sqrt(2.0) / np.pi * lon * np.cos(t), np.sqrt(2.0) * np.sin(t)], axis=1)


def unproject(XY: np.ndarray, projection: str = "latlong") -> np.ndarray:
    """The sphere's points of plane points ``XY``; NaN rows outside the projection's frame.

    Parameters
    ----------
    XY : (k, 2) float array
    projection : {"latlong", "mollweide", "stereographic"}

    Returns
    -------
    S : (k, 3) float array of unit vectors (NaN outside the frame)
    """
    _check(projection)
    XY = np.asarray(XY, dtype=float)
    x, y = XY[:, 0], XY[:, 1]
    if projection == "stereographic":  # the paper's inverse projection, turned north side up
        return inverse_stereographic(x + 1j * y) * [1.0, 1.0, -1.0]
    if projection == "latlong":
        lon, lat = np.radians(x), np.radians(y)
        inside = (np.abs(x) <= 180.0 + 1e-9) & (np.abs(y) <= 90.0 + 1e-9)
    else:
        inside = x * x / 8.0 + y * y / 2.0 <= 1.0 + 1e-12  # (the frame itself, to rounding)
        t = np.arcsin(np.clip(y / np.sqrt(2.0), -1.0, 1.0))
        lat = np.arcsin(np.clip((2.0 * t + np.sin(2.0 * t)) / np.pi, -1.0, 1.0))
        c = np.cos(t)
        lon = np.where(c > 1e-12, np.pi * x / (2.0 * np.sqrt(2.0) * np.maximum(c, 1e-12)), 0.0)
    S = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=1)
    S[~inside] = np.nan
    return S


def flat_mesh(V: np.ndarray, F: np.ndarray, S: np.ndarray, projection: str = "latlong") -> FlatMesh:
    """The surface flattened through ``projection`` of its sphere map, as a mesh with ``z = 0``.

    Parameters
    ----------
    V : (n, 3) float array, the input surface
    F : (m, 3) int array
    S : (n, 3) float array, its sphere map
    projection : {"latlong", "mollweide", "stereographic"}

    Returns
    -------
    FlatMesh
        latlong and mollweide: split along the date line and at the poles (the copies after the
        input's vertices, ``vertex_map`` naming their input vertex), every face kept;
        stereographic: the input's vertices in order, the faces whose image is turned over (the
        few around the projection point, which runs to infinity) left out (``faces`` lists those
        kept).

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.icosphere(2)
    >>> fm = flat_mesh(V, F, V, "stereographic")
    >>> bool(np.array_equal(fm.vertex_map[: len(V)], np.arange(len(V)))), bool(np.all(fm.V[:, 2] == 0))
    (True, True)
    """
    from conformap.texture import texture_coordinates

    _check(projection)
    S = np.asarray(S, dtype=float)
    F = np.asarray(F)
    if projection == "stereographic":
        XY = project(S, projection)
        a, b, c = (XY[F[:, k]] for k in range(3))
        turn = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        keep = np.flatnonzero((turn > 0) & np.all(np.isfinite(XY[F]), axis=(1, 2)))
        P = np.zeros((len(S), 3))
        P[:, :2] = np.where(np.isfinite(XY), XY, 0.0)
        return FlatMesh(P, F[keep], np.arange(len(S)), keep, projection)
    # The texture's seam is at longitude 0; turned half round, it falls on the frame's edge (180).
    t = texture_coordinates(V, F, S * [-1.0, -1.0, 1.0])
    lon = t.UV[:, 0] * 2.0 * np.pi - np.pi  # seam copies run past 180 degrees: unwrapped
    lat = (t.UV[:, 1] - 0.5) * np.pi
    if projection == "latlong":
        XY = np.degrees(np.stack([lon, lat], axis=1))
    else:
        th = _mollweide_theta(lat)
        XY = np.stack([2.0 * np.sqrt(2.0) / np.pi * lon * np.cos(th), np.sqrt(2.0) * np.sin(th)], axis=1)
    P = np.zeros((len(XY), 3))
    P[:, :2] = XY
    return FlatMesh(P, t.F, t.vertex_map, np.arange(len(F)), projection)


def _frame(projection: str) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` of a projection's image."""
    if projection == "latlong":
        return -180.0, 180.0, -90.0, 90.0
    if projection == "mollweide":
        a, b = 2.0 * np.sqrt(2.0), np.sqrt(2.0)
        return -a, a, -b, b
    return -STEREO_EXTENT, STEREO_EXTENT, -STEREO_EXTENT, STEREO_EXTENT


def flat_raster(
    S: np.ndarray, F: np.ndarray, values: np.ndarray, projection: str = "latlong", width: int = 1200
) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """Per-vertex ``values`` sampled on a pixel grid of ``projection``'s plane.

    Each pixel's centre is taken back to the sphere (:func:`unproject`), located in a triangle
    of the map next to its nearest vertex, and given the value interpolated there (linearly,
    by the triangle's barycentric coordinates). Pixels outside the projection's frame are NaN.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors, the map
    F : (m, 3) int array
    values : (n,) float array
    projection : {"latlong", "mollweide", "stereographic"}
    width : int
        Pixels across; the height follows the frame's aspect.

    Returns
    -------
    image : (height, width) float array, row 0 at the top
    extent : (xmin, xmax, ymin, ymax), for ``matplotlib.pyplot.imshow(..., extent=extent)``
    """
    from scipy.spatial import cKDTree

    _check(projection)
    S, F, values = np.asarray(S, float), np.asarray(F), np.asarray(values, float)
    x0, x1, y0, y1 = _frame(projection)
    height = max(1, int(round(width * (y1 - y0) / (x1 - x0))))
    xs = x0 + (np.arange(width) + 0.5) * (x1 - x0) / width
    ys = y1 - (np.arange(height) + 0.5) * (y1 - y0) / height
    X, Y = np.meshgrid(xs, ys)
    P = unproject(np.stack([X.ravel(), Y.ravel()], axis=1), projection)
    out = np.full(len(P), np.nan)
    ok = np.flatnonzero(np.all(np.isfinite(P), axis=1))
    if ok.size:
        _, near = cKDTree(S).query(P[ok], k=min(NEAREST, len(S)))
        out[ok] = _interpolate(S, F, values, P[ok], near.reshape(len(ok), -1))
    return out.reshape(height, width), (x0, x1, y0, y1)


def _interpolate(S, F, values, P, near):
    """Values at the points ``P`` (on the sphere), from the triangles around their nearest vertices.

    ``near`` (k, NEAREST): the nearest vertices of each point; of the triangles around them, the
    one whose cone holds the point (or, where rounding or a sliver leaves none, the nearest miss)
    gives the barycentric weights.
    """
    import scipy.sparse as sp

    m = len(F)
    inc = sp.csr_matrix((np.ones(3 * m), (F.ravel(), np.repeat(np.arange(m), 3))), shape=(len(S), m))
    deg = np.diff(inc.indptr)
    # the triangle's corners as the columns of a basis: P = B @ w, w >= 0 inside its cone
    Binv = np.linalg.inv(np.stack([S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]], axis=2))
    best_w = np.zeros((len(P), 3))
    best_f = np.zeros(len(P), dtype=np.int64)
    best_score = np.full(len(P), -np.inf)
    for j in range(near.shape[1]):
        todo = np.flatnonzero(best_score < 0)  # not yet inside a triangle
        if not todo.size:
            break
        v = near[todo, j]
        for k in range(int(deg[v].max())):
            idx = todo[deg[v] > k]
            f = inc.indices[inc.indptr[near[idx, j]] + k]
            w = np.einsum("ijk,ik->ij", Binv[f], P[idx])
            score = w.min(axis=1) / np.abs(w).sum(axis=1)  # >= 0 inside; the least negative otherwise
            better = score > best_score[idx]
            sel = idx[better]
            best_score[sel], best_f[sel], best_w[sel] = score[better], f[better], w[better]
    w = np.clip(best_w, 0.0, None)
    w /= np.maximum(w.sum(axis=1, keepdims=True), np.finfo(float).tiny)
    return np.einsum("ij,ij->i", w, values[F[best_f]])
