"""Canonical surfaces generated in code, shared by tests, examples and the demo, and one real brain.

Every closed surface here is genus 0 and oriented with outward normals unless its
docstring says otherwise; :func:`torus` and :func:`two_spheres` exist to be rejected.
:func:`disk_patch`, :func:`face_patch`, :func:`hemisphere` and :func:`strip` are disks (one
boundary loop) for :func:`conformap.disk_map`; :func:`holed_sphere` has holes for ``fill_holes``.
:func:`pycortex_brain` is a real cortical surface shipped with the package (BSD-2-Clause).
"""

from __future__ import annotations

import numpy as np

from conformap._exceptions import OptionError

__all__ = [
    "tetrahedron",
    "octahedron",
    "icosahedron",
    "icosphere",
    "subdivide",
    "ellipsoid",
    "bumpy_sphere",
    "tooth",
    "brain_like",
    "pycortex_brain",
    "vase",
    "torus",
    "two_spheres",
    "disk_patch",
    "face_patch",
    "hemisphere",
    "strip",
    "holed_sphere",
    "sphere_with_handle",
]


def tetrahedron() -> tuple[np.ndarray, np.ndarray]:
    """Regular tetrahedron inscribed in the unit sphere.

    Returns
    -------
    V : (4, 3) float array
    F : (4, 3) int array, outward

    Examples
    --------
    >>> V, F = tetrahedron()
    >>> V.shape, F.shape
    ((4, 3), (4, 3))
    """
    V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3.0)
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    return V, F


def octahedron() -> tuple[np.ndarray, np.ndarray]:
    """Regular octahedron with vertices at ``±e_x, ±e_y, ±e_z``.

    Returns
    -------
    V : (6, 3) float array
        Rows: +x, -x, +y, -y, +z, -z.
    F : (8, 3) int array, outward
    """
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return V, F


def icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """Regular icosahedron inscribed in the unit sphere.

    Returns
    -------
    V : (12, 3) float array
    F : (20, 3) int array, outward
    """
    t = (1.0 + np.sqrt(5.0)) / 2.0
    V = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        float,
    )
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    F = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )
    return V, F


def icosphere(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere from a subdivided icosahedron: ``10 * 4**k + 2`` vertices.

    Parameters
    ----------
    subdivisions : int
        Number of 1-to-4 splits (``5`` gives 10,242 vertices).

    Returns
    -------
    V : (n, 3) float array on the unit sphere
    F : (m, 3) int array, outward

    Examples
    --------
    >>> V, F = icosphere(2)
    >>> len(V), len(F)
    (162, 320)
    """
    if subdivisions < 0:
        raise OptionError(f"subdivisions must be >= 0, got {subdivisions}")
    V, F = icosahedron()
    for _ in range(subdivisions):
        V, F = subdivide(V, F)
        V /= np.linalg.norm(V, axis=1, keepdims=True)
    return V, F


def subdivide(V: np.ndarray, F: np.ndarray, times: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into four at its edges' midpoints, ``times`` times (the shape unchanged).

    The input's vertices come first, in their order; each split adds one vertex per edge, so a
    closed mesh of ``n`` vertices has ``4**times * (n - 2) + 2`` after (``benchmarks/speed.py``
    maps such copies of real meshes at millions of vertices).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    times : int

    Returns
    -------
    V : (n', 3) float array
    F : (4**times * m, 3) int array, oriented as ``F``

    Examples
    --------
    >>> V, F = subdivide(*tetrahedron(), times=2)
    >>> len(V), len(F)
    (34, 64)
    """
    if times < 0:
        raise OptionError(f"times must be >= 0, got {times}")
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)
    for _ in range(times):
        n, m = len(V), len(F)
        e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e[:, 0] * n + e[:, 1], return_inverse=True)
        mid = (V[uniq // n] + V[uniq % n]) / 2.0
        a, b, c = (n + inv[:m], n + inv[m : 2 * m], n + inv[2 * m :])  # midpoints of 01, 12, 20
        F = np.concatenate(
            [np.stack(x, axis=1) for x in ((F[:, 0], a, c), (F[:, 1], b, a), (F[:, 2], c, b), (a, b, c))]
        )
        V = np.concatenate([V, mid])
    return V, F


def ellipsoid(
    axes: tuple[float, float, float] = (1.0, 0.7, 0.4), subdivisions: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere scaled along the coordinate axes.

    Parameters
    ----------
    axes : tuple of 3 float
        Semi-axes along x, y, z.
    subdivisions : int

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward
    """
    V, F = icosphere(subdivisions)
    return V * np.asarray(axes, float), F


def bumpy_sphere(subdivisions: int = 4, amplitude: float = 0.25, frequency: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A sphere with smooth radial bumps and dents, like the paper's Figure 1 surface.

    The radius is ``1 + amplitude * sin(f x) sin(f y) sin(f z)`` (a star-shaped
    surface with concave and convex regions).

    Parameters
    ----------
    subdivisions : int
        Icosphere level (``4`` gives 2,562 vertices).
    amplitude : float
        Bump height relative to the radius; below 1 keeps the surface embedded.
    frequency : int

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward
    """
    if not 0 <= amplitude < 1:
        raise OptionError(f"amplitude must be in [0, 1), got {amplitude}")
    U, F = icosphere(subdivisions)
    f = float(frequency)
    r = 1.0 + amplitude * np.sin(f * U[:, 0]) * np.sin(f * U[:, 1]) * np.sin(f * U[:, 2])
    return U * r[:, None], F


def _radial(subdivisions: int, radius) -> tuple[np.ndarray, np.ndarray]:
    """A star-shaped surface: icosphere directions ``U`` scaled by ``radius(U)``."""
    U, F = icosphere(subdivisions)
    return U * radius(U)[:, None], F


def tooth(subdivisions: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """A molar-like surface: a crown with four cusps above two long roots (paper, Figure 2).

    Star-shaped (a radius over the sphere's directions), so it is embedded and genus 0.

    Parameters
    ----------
    subdivisions : int
        Icosphere level (``5`` gives 10,242 vertices).

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward

    Examples
    --------
    >>> V, F = tooth(3)
    >>> V.shape, bool(V[:, 2].min() < -1.5 < 0.8 < V[:, 2].max())
    ((642, 3), True)
    """
    cusps = np.array([[0.45, 0.45, 0.77], [-0.45, 0.45, 0.77], [0.45, -0.45, 0.77], [-0.45, -0.45, 0.77]])
    roots = np.array([[0.42, 0.0, -0.91], [-0.42, 0.0, -0.91]])

    def radius(U: np.ndarray) -> np.ndarray:
        r = 0.9 + 0.25 * np.exp(-((U[:, None, :] - cusps) ** 2).sum(-1) / 0.08).sum(axis=1)
        r += 1.3 * np.exp(-((U[:, None, :] - roots) ** 2).sum(-1) / 0.05).sum(axis=1)
        return r * (1.0 - 0.15 * U[:, 2] ** 2)  # a narrower neck between crown and roots

    return _radial(subdivisions, radius)


def brain_like(subdivisions: int = 5, folds: float = 9.0, depth: float = 0.07) -> tuple[np.ndarray, np.ndarray]:
    """A folded, hemisphere-like surface: an ellipsoid with gyri and sulci (paper, Figure 4).

    Parameters
    ----------
    subdivisions : int
        Icosphere level.
    folds : float
        Spatial frequency of the folds.
    depth : float
        Fold depth relative to the size.

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward
    """

    def radius(U: np.ndarray) -> np.ndarray:
        x, y, z = U.T
        wave = np.sin(folds * x + 2 * np.sin(3 * y)) * np.cos(folds * y - 1.5 * np.sin(2 * z)) + np.sin(folds * z + x)
        return 1.0 + depth * wave

    V, F = _radial(subdivisions, radius)
    return V * np.array([1.35, 0.85, 1.0]), F


def pycortex_brain() -> tuple[np.ndarray, np.ndarray]:
    """A real right-hemisphere white-matter surface: pycortex's sample subject S1, decimated.

    10,002 vertices and 20,000 triangles, in millimetres, RAS axes (x right, y anterior, z
    superior); made by ``scripts/make_gallery_brain.py`` from pycortex 1.4.0's
    ``filestore/db/S1/surfaces/wm_rh.gii`` (BSD-2-Clause, Regents of the University of
    California; the licence is in ``conformap/data/README.md``).

    Returns
    -------
    V : (10002, 3) float array
    F : (20000, 3) int array, outward

    Examples
    --------
    >>> V, F = pycortex_brain()
    >>> V.shape, F.shape
    ((10002, 3), (20000, 3))
    """
    return _shipped("brain_rh_white_S1_20k.npz")


def _shipped(name: str) -> tuple[np.ndarray, np.ndarray]:
    """A mesh shipped in ``conformap/data`` (``V`` and ``F`` of an ``.npz``) as float64 and int64."""
    from importlib.resources import files

    with files("conformap").joinpath(f"data/{name}").open("rb") as fh:
        data = np.load(fh)
        return data["V"].astype(np.float64), data["F"].astype(np.int64)


def spot() -> tuple[np.ndarray, np.ndarray]:
    """Keenan Crane's Spot, a cow: a closed genus-0 statue with horns, ears, legs and a tail.

    2,930 vertices and 5,856 triangles, y up (CC0 1.0, from Keenan Crane's 3D model repository;
    ``conformap/data/README.md``).

    Returns
    -------
    V : (2930, 3) float array
    F : (5856, 3) int array, outward

    Examples
    --------
    >>> V, F = spot()
    >>> V.shape, F.shape
    ((2930, 3), (5856, 3))
    """
    return _shipped("spot.npz")


def vase(n_around: int = 96, n_wall: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """A thick-walled vase with sharp edges: outer wall, lip, rim and inner wall as one closed surface.

    A surface of revolution of a profile that runs from the centre of the base out,
    up the outer wall (bulging, then narrowing to a flared lip), over the rim and
    down the inner wall to the centre of the inner floor; concave, so its inside is
    seen only from within (paper, Figure 3).

    Parameters
    ----------
    n_around : int
        Points around each ring.
    n_wall : int
        Profile points on each wall.

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward

    Examples
    --------
    >>> from conformap.mesh.checks import validate
    >>> V, F = vase(32, 12)
    >>> validate(V, F).genus
    0
    """
    t = np.linspace(0.0, 1.0, n_wall)
    outer_r = 0.55 + 0.35 * np.sin(np.pi * t * 0.9) - 0.18 * t + 0.12 * t**6
    outer = np.stack([outer_r, 2.0 * t], axis=1)
    base = np.stack([np.linspace(0.0, outer_r[0], 8)[1:-1], np.zeros(6)], axis=1)
    lip = np.array([[outer_r[-1] + 0.08, 2.0], [outer_r[-1] + 0.08, 2.05], [outer_r[-1] - 0.06, 2.05]])
    inner = np.stack([outer_r[::-1] - 0.1, 2.0 * t[::-1] * 0.93 + 0.12], axis=1)[1:]
    floor = np.stack([np.linspace(inner[-1, 0], 0.0, 8)[1:-1], np.full(6, 0.12)], axis=1)
    profile = np.vstack([base, outer, lip, inner, floor])  # rings, from the outer base to the inner floor
    a = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    rings = np.stack(
        [
            profile[:, None, 0] * np.cos(a),
            profile[:, None, 0] * np.sin(a),
            np.broadcast_to(profile[:, None, 1], (len(profile), n_around)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    V = np.vstack([[0.0, 0.0, 0.0], rings, [0.0, 0.0, 0.12]])
    k, n = len(profile), n_around
    idx = 1 + np.arange(k * n).reshape(k, n)
    nxt = np.roll(idx, -1, axis=1)
    quads = [np.stack([idx[:-1], idx[1:], nxt[1:]], -1), np.stack([idx[:-1], nxt[1:], nxt[:-1]], -1)]
    F = [q.reshape(-1, 3) for q in quads]
    F.append(np.stack([np.zeros(n, int), idx[0], nxt[0]], -1))  # base centre fan
    F.append(np.stack([np.full(n, len(V) - 1), nxt[-1], idx[-1]], -1))  # inner floor centre fan
    F = np.vstack(F)
    from conformap.mesh.geometry import signed_volume

    if signed_volume(V, F) < 0:
        F = F[:, ::-1]
    return V, np.ascontiguousarray(F)


def torus(R: float = 1.0, r: float = 0.35, n_major: int = 24, n_minor: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A genus-1 torus (invalid for a sphere map; for tests and examples of errors).

    Returns
    -------
    V : (n_major * n_minor, 3) float array
    F : (2 * n_major * n_minor, 3) int array, outward
    """
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    u, v = 2 * np.pi * i / n_major, 2 * np.pi * j / n_minor
    V = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)], -1).reshape(-1, 3)

    def idx(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return (a % n_major) * n_minor + (b % n_minor)

    a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return V, F


def two_spheres(subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Two disjoint icospheres in one mesh (invalid: two components).

    Returns
    -------
    V : (2n, 3) float array
    F : (2m, 3) int array, outward
    """
    V, F = icosphere(subdivisions)
    return np.concatenate([V, V + [3.0, 0, 0]]), np.concatenate([F, F + len(V)])


def _upward(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``F`` with every face turned counter-clockwise seen from +z (for surfaces over the xy plane)."""
    a, b, c = (V[F[:, k], :2] for k in range(3))
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    return np.where((det < 0)[:, None], F[:, [0, 2, 1]], F)


def disk_patch(rings: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A flat triangulated unit disk in the plane ``z = 0``: ring ``k`` of ``rings`` has ``6k`` vertices.

    Returns
    -------
    V : (1 + 3 rings (rings + 1), 3) float array; vertex 0 at the centre
    F : (m, 3) int array, counter-clockwise seen from +z
    """
    from scipy.spatial import Delaunay

    pts = [np.zeros((1, 2))]
    for k in range(1, rings + 1):
        t = 2 * np.pi * (np.arange(6 * k) + 0.5 * (k % 2)) / (6 * k)
        pts.append(k / rings * np.stack([np.cos(t), np.sin(t)], axis=1))
    xy = np.concatenate(pts)
    F = Delaunay(xy).simplices.astype(np.int64)
    V = np.column_stack([xy, np.zeros(len(xy))])
    return V, _upward(V, F)


def face_patch(rings: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A face-like open surface: :func:`disk_patch` lifted by a domed height with a nose and eye sockets.

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, counter-clockwise seen from +z (the face looks up)
    """
    V, F = disk_patch(rings)
    x, y = V[:, 0], V[:, 1]
    z = 0.5 * (1 - x * x - y * y) + 0.35 * np.exp(-(x * x + (y + 0.05) ** 2) / 0.02)
    for ex in (-0.35, 0.35):
        z -= 0.12 * np.exp(-((x - ex) ** 2 + (y - 0.3) ** 2) / 0.015)
    V[:, 2] = z
    return V, F


def hemisphere(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The faces of :func:`icosphere` with their centroid below the equator, reindexed: a bowl.

    Returns
    -------
    V : (n, 3) float array on the unit sphere
    F : (m, 3) int array, outward (clockwise seen from above)
    """
    V, F = icosphere(subdivisions)
    keep = F[V[F].mean(axis=1)[:, 2] < 0]
    used, F2 = np.unique(keep, return_inverse=True)
    return V[used], F2.reshape(-1, 3)


def strip(length: float = 10.0, n_along: int = 100, n_across: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """A long rectangle ``length`` by 1, bent into a half-turn helix (not planar), as a disk's extreme case.

    Returns
    -------
    V : ((n_along + 1) (n_across + 1), 3) float array
    F : (2 n_along n_across, 3) int array
    """
    s, t = np.meshgrid(np.linspace(0, length, n_along + 1), np.linspace(0, 1, n_across + 1), indexing="ij")
    phi = np.pi * s / length
    V = np.stack([s, (t - 0.5) * np.cos(phi), (t - 0.5) * np.sin(phi)], -1).reshape(-1, 3)
    idx = np.arange(len(V)).reshape(n_along + 1, n_across + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return V, F


def holed_sphere(subdivisions: int = 3, holes: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """:func:`icosphere` with the triangles around ``holes`` (at most 6) vertices removed: small holes.

    The holes are around the vertices nearest ``+x, -x, +y, -y, +z, -z``, in that order; the
    removed vertices are dropped and the rest reindexed in order.

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward
    """
    V, F = icosphere(subdivisions)
    if not 0 <= holes <= 6:
        raise OptionError(f"holes must be 0 to 6, got {holes!r}")
    centres = np.argmax(V @ np.concatenate([np.eye(3), -np.eye(3)])[[0, 3, 1, 4, 2, 5][:holes]].T, axis=0)
    keep = F[~np.isin(F, centres).any(axis=1)]
    used, F2 = np.unique(keep, return_inverse=True)
    return V[used], F2.reshape(-1, 3)


def sphere_with_handle(
    subdivisions: int = 3, rings: int = 4, bulge: float = 0.25, neck: float = 0.2
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`icosphere` with a thin tube from near its north pole to a point beside it: genus 1, a tiny handle.

    The fans of the north pole and of a vertex of the same valence nearby are removed and their
    two holes joined by a tube of ``rings`` rings bowed ``bulge`` outwards, its inner rings
    shrunk to ``neck`` of the holes' size (the default's thinnest loop: about 3.5% of the
    bounding box's diagonal). For :func:`conformap.mesh.prepare.remove_handles`.

    Returns
    -------
    V : (n, 3) float array
    F : (m, 3) int array, outward, closed, genus 1
    """
    from conformap.mesh.topology import boundary_loops

    V, F = icosphere(subdivisions)
    valence = np.bincount(F.ravel(), minlength=len(V))
    a = int(np.argmax(V[:, 2]))
    near = np.argsort(np.linalg.norm(V - V[a], axis=1))
    b = int(next(v for v in near[1:] if valence[v] == valence[a] and np.linalg.norm(V[v] - V[a]) > 0.5))
    keep = F[~np.isin(F, [a, b]).any(axis=1)]
    loops = boundary_loops(keep)
    A = next(
        lp for lp in loops if np.linalg.norm(V[lp].mean(axis=0) - V[a]) < np.linalg.norm(V[lp].mean(axis=0) - V[b])
    )
    B = next(lp for lp in loops if lp is not A)[::-1]
    shift = min(range(len(B)), key=lambda k: float(np.linalg.norm(V[np.roll(B, -k)] - V[A], axis=1).sum()))
    B = np.roll(B, -shift)
    up = V[A].mean(axis=0) + V[B].mean(axis=0)
    up /= np.linalg.norm(up)
    ring_ids, new = [A], []
    for j in range(1, rings):
        t = j / rings
        pts = (1 - t) * V[A] + t * V[B]
        pts = pts.mean(axis=0) + neck * (pts - pts.mean(axis=0)) + bulge * np.sin(np.pi * t) * up
        ring_ids.append(len(V) + len(new) * len(A) + np.arange(len(A)))
        new.append(pts)
    ring_ids.append(B)
    V = np.concatenate([V, *new])
    tube = []
    k = len(A)
    for r0, r1 in zip(ring_ids[:-1], ring_ids[1:], strict=True):
        for i in range(k):
            i1 = (i + 1) % k
            tube += [[r0[i1], r0[i], r1[i]], [r0[i1], r1[i], r1[i1]]]
    F = np.concatenate([keep, np.array(tube)])
    used, F = np.unique(F, return_inverse=True)
    return V[used], F.reshape(-1, 3)
