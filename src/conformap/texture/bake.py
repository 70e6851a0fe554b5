"""Shading and data computed on the texture grid (the paper's 5.2): baking.

"Given a mapping from 3D geometry to a 2D texture, lighting and interpolation can be performed on
a regular grid in two dimensional space instead of three dimensions": each texel is taken to its
point on the surface (:func:`conformap.texture.raster.rasterise`), where the layers are evaluated
from the vertices' normals and values, then the image is dilated across the seams
(:func:`conformap.texture.raster.dilate`) so that filtering never reads the background.

Layers: ``"normal"``, the object-space normal map (``(n + 1) / 2`` per channel); ``"tangent"``,
the tangent-space one (glTF's ``normalTexture``: in each texel's frame of MikkTSpace's tangent,
bitangent and normal, :mod:`conformap.texture.tangents`); ``"lighting"``,
the texture (or white) lit by directional lights, diffuse, from interpolated normals;
``"curvature"``, the mean curvature; and any per-vertex values given by name (an overlay).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from conformap._numeric import tangent_frame
from conformap.mesh.geometry import vertex_normals
from conformap.texture import LAYOUTS
from conformap.texture.raster import TexelCover, margin_sources, rasterise
from conformap.texture.tangents import corner_tangents

__all__ = ["BakedTextures", "bake", "LIGHTS", "AMBIENT", "MARGIN"]

#: Texels of margin dilated across the seams by default (Blender's default).
MARGIN = 16
#: The default lights: (direction towards the light, intensity); a key light from the upper front
#: right and a dimmer fill from the left.
LIGHTS = (((0.4, 0.5, 0.77), 0.8), ((-0.7, 0.2, 0.3), 0.3))
#: The light every texel gets whatever its normal.
AMBIENT = 0.15
#: The layers that are not per-vertex values given by name.
BUILT_IN = ("lighting", "normal", "tangent", "curvature", "occlusion")
#: Rays a texel casts for ``"occlusion"`` by default.
SAMPLES = 64
#: Rays cast at once (each about 100 bytes on the way).
RAY_CHUNK = 1_000_000
#: How far off the surface a ray starts, a share of the bounding box's diagonal.
RAY_OFFSET = 1e-5
#: How far outside the mesh a ray towards a finer source starts (``source``), a share of the
#: bounding box's diagonal (Blender's cage extrusion).
CAGE = 0.02


@dataclass(frozen=True)
class BakedTextures:
    """The baked images, each ``(height, width)`` or ``(height, width, 3)`` floats, row 0 the top.

    Attributes
    ----------
    images : dict of str to array
        By layer: ``"lighting"`` RGB in [0, 1], ``"normal"`` RGB in [0, 1] (``(n + 1) / 2``), scalar
        layers (``"curvature"``, overlays) in their own units.
    covered : (height, width) bool array
        The texels a triangle covers (the rest hold the margin's or 0).
    cover : TexelCover
        Which triangle each texel shows and where.
    normals : (k, 3) float array or None
        The vertex normals the layers were baked with (a viewer of a tangent-space normal map
        must shade with them: a glTF written with the bake stores them).
    """

    images: dict[str, np.ndarray] = field(default_factory=dict)
    covered: np.ndarray | None = None
    cover: TexelCover | None = None
    normals: np.ndarray | None = None


def bake(
    V: np.ndarray,
    F: np.ndarray,
    UV: np.ndarray,
    size: int | tuple[int, int] = 1024,
    *,
    layers: Sequence[str] = ("lighting", "normal"),
    values: Mapping[str, np.ndarray] | None = None,
    normals: np.ndarray | None = None,
    image: np.ndarray | None = None,
    lights=LIGHTS,
    ambient: float = AMBIENT,
    margin: int = MARGIN,
    samples: int = SAMPLES,
    source: tuple[np.ndarray, np.ndarray] | None = None,
    cage: float = CAGE,
    layout: str = "latlong",
    border: float = 0.0,
    progress=None,
) -> BakedTextures:
    """Bake layers on the texture grid of a mesh with texture coordinates.

    Parameters
    ----------
    V : (k, 3) float array
        The textured mesh's vertices (seam copies included: a :class:`~conformap.texture.UVMesh`'s).
    F : (m, 3) int array
    UV : (k, 2) float array
    size : int or (width, height)
        The images' texels (an int: a square).
    layers : sequence of str
        ``"lighting"``, ``"normal"``, ``"curvature"`` or a name of ``values``.
    values : mapping of str to (k,) float arrays, optional
        Per-vertex layers by name (overlays).
    normals : (k, 3) float array, optional
        Unit vertex normals (default :func:`conformap.mesh.geometry.vertex_normals` of ``V, F``
        with the seam copies, the vertices of one position, welded back: the normals and
        curvature do not break at seams).
    image : (h, w, 3) uint8 array, optional
        The texture the lighting shades (default white).
    lights : sequence of (direction (3,), intensity)
    ambient : float
    margin : int
        Texels dilated across the seams.
    samples : int
        Rays per texel for ``"occlusion"`` (ambient occlusion: the share of a cosine-weighted
        hemisphere of rays from the texel's point that leave the surface; 1 open, 0 closed in),
        cast by Embree through trimesh (the ``bake`` extra).
    source : (V, F) of a finer mesh of the same shape, optional
        Detail from it (the ``bake`` extra): each texel's point is carried along its normal to the
        source's surface (a ray from ``cage`` outside, the first hit within twice that), where the
        normal, lighting and occlusion layers are evaluated; a texel whose ray misses keeps its own.
    cage : float
        That distance, a share of the bounding box's diagonal.
    layout : {"latlong", "octahedral"}
        The layout of ``UV`` (:attr:`conformap.texture.UVMesh.layout`): latitude/longitude
        repeats in ``u``; the octahedral image's border is drawn from the copies of the square
        beside it (:func:`conformap.texture.octahedral.tiled`), and ``image`` must be in it.
    border : float
        The octahedral image's border (:attr:`conformap.texture.UVMesh.border`).
    progress : callable, optional
        Called with ``"bake LAYER"`` as each layer starts.

    Returns
    -------
    BakedTextures

    Raises
    ------
    ValueError
        For an unknown layer or a size that is not a positive number of texels.

    Examples
    --------
    >>> from conformap import gallery, sphere_map
    >>> from conformap.texture import texture_coordinates
    >>> V, F = gallery.icosphere(3)
    >>> t = texture_coordinates(V, F, sphere_map(V, F).S)
    >>> b = bake(t.V, t.F, t.UV, 64, layers=["normal", "curvature"])
    >>> b.images["normal"].shape, bool(b.covered.mean() > 0.9)
    ((64, 64, 3), True)
    """
    width, height = (size, size) if np.isscalar(size) else size
    if not (1 <= int(width) <= 16384 and 1 <= int(height) <= 16384):
        raise ValueError(f"a baked image must be 1 to 16384 texels a side, got {width} x {height}")
    values = dict(values or {})
    unknown = [name for name in layers if name not in BUILT_IN and name not in values]
    if unknown:
        raise ValueError(f"unknown layers {unknown}: choose from {', '.join(BUILT_IN)} or a name of values")
    V, F, UV = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64), np.asarray(UV, dtype=float)
    cover = _cover(UV, F, (int(width), int(height)), layout, border)
    covered = cover.covered
    n = P = None
    rays_on = (V, F)
    N = own = None
    if any(name in layers for name in ("lighting", "normal", "tangent", "occlusion")):
        N = _welded(vertex_normals, V, F) if normals is None else np.asarray(normals, dtype=float)
        n, P = _unit_rows(cover.interpolate(N, F)), cover.interpolate(V, F)
        own = n
        if source is not None:
            rays_on = tuple(np.asarray(a) for a in source)
            P, n = _onto(rays_on, P, n, covered, cage * float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))))
    rows, cols = margin_sources(covered, margin, wrap=layout == "latlong")
    images = {}
    for name in layers:
        if progress is not None:
            progress(f"bake {name}")
        if name == "normal":
            img = np.where(covered[..., None], 0.5 * (n + 1.0), 0.5)
        elif name == "tangent":
            img = _tangent_space(cover, F, corner_tangents(V, F, N, UV), own, n)
        elif name == "lighting":
            img = _lit(n, covered, image, lights, ambient)
        elif name == "occlusion":
            img = _occlusion(*rays_on, P, n, covered, samples)
        elif name == "curvature":
            from conformap.linalg.laplacian import mean_curvature

            img = cover.interpolate(_welded(mean_curvature, V, F), F)
        else:
            img = cover.interpolate(values[name], F)
        images[name] = img[rows, cols]
    return BakedTextures(images, covered, cover, N)


def _cover(UV: np.ndarray, F: np.ndarray, size: tuple[int, int], layout: str, border: float) -> TexelCover:
    """Which face each texel shows, in the layout's way (see :func:`bake`)."""
    if layout == "latlong":
        return rasterise(UV, F, size)
    if layout != "octahedral":
        raise ValueError(f"unknown layout {layout!r}: choose from {', '.join(LAYOUTS)}")
    from conformap.texture.octahedral import tiled

    UV2, F2, face = tiled(UV, F, border)
    c = rasterise(UV2, F2, size, wrap=False)
    return TexelCover(np.where(c.covered, face[np.maximum(c.face, 0)], -1), c.bary)


def _tangent_space(cover: TexelCover, F: np.ndarray, T: np.ndarray, own: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The normals ``n`` in each texel's tangent frame, ``(x, y, z + 1) / 2``-encoded as glTF's
    normal textures are ((0.5, 0.5, 1) where the surface's own normal, and uncovered): the frame
    of the corners' tangents ``T`` (m, 3, 4) interpolated, made orthogonal to the mesh's own
    interpolated normal ``own``, and the bitangent ``w * cross(own, t)``, as glTF's viewers build it."""
    covered = cover.covered
    corners = np.arange(3 * len(F)).reshape(-1, 3)  # (the tangents are per corner: each its own "vertex")
    tw = cover.interpolate(T.reshape(-1, 4), corners)
    t, w = tw[..., :3], np.where(tw[..., 3] < 0, -1.0, 1.0)
    t = _unit_rows(t - np.sum(t * own, axis=-1, keepdims=True) * own)
    b = w[..., None] * np.cross(own, t)
    local = np.stack([np.sum(n * t, axis=-1), np.sum(n * b, axis=-1), np.sum(n * own, axis=-1)], axis=-1)
    return np.where(covered[..., None], 0.5 * (_unit_rows(local) + 1.0), np.array([0.5, 0.5, 1.0]))


def _welded(per_vertex, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """``per_vertex(V, F)`` of the surface with its seam copies (the vertices of one position)
    welded back, given to each copy: normals and curvature that do not break at the seams."""
    Vw, weld = np.unique(V, axis=0, return_inverse=True)
    weld = weld.ravel()
    return per_vertex(Vw, weld[F])[weld]


def _lit(n: np.ndarray, covered: np.ndarray, image: np.ndarray | None, lights, ambient: float) -> np.ndarray:
    """Diffuse shading of the texture (white where none) at each texel, RGB in [0, 1]."""
    shade = np.full(covered.shape, float(ambient))
    for direction, intensity in lights:
        d = np.asarray(direction, dtype=float)
        d = d / np.linalg.norm(d)
        shade += float(intensity) * np.clip(n @ d, 0.0, None)
    h, w = covered.shape
    albedo = np.ones((h, w, 3)) if image is None else _resampled(image, w, h)
    return np.clip(albedo * shade[..., None], 0.0, 1.0) * covered[..., None]


def _rays(V: np.ndarray, F: np.ndarray, feature: str):
    """Embree's ray queries on a mesh, through trimesh (the ``bake`` extra)."""
    from conformap._optional import require

    require("embreex", extra="bake", feature=feature)
    trimesh = require("trimesh", extra="bake", feature=feature)
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    return RayMeshIntersector(trimesh.Trimesh(np.asarray(V, float), np.asarray(F), process=False))


def _unit_rows(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), np.finfo(float).tiny)


def _onto(source, P: np.ndarray, n: np.ndarray, covered: np.ndarray, reach: float):
    """Each covered texel's point and normal carried to the ``source`` surface: the first hit of a
    ray from ``reach`` outside along ``-n``, within ``2 reach``, and the source's interpolated
    normal there; a texel whose ray misses keeps its own."""
    Vs, Fs = source
    rays = _rays(Vs, Fs, "baking from a finer mesh")
    idx = np.flatnonzero(covered.ravel())
    Pc, nc = P.reshape(-1, 3)[idx], n.reshape(-1, 3)[idx]
    origins = Pc + reach * nc
    tri, ray, loc = rays.intersects_id(origins, -nc, multiple_hits=False, return_locations=True)
    near = np.linalg.norm(loc - origins[ray], axis=1) <= 2.0 * reach
    tri, ray, loc = tri[near], ray[near], loc[near]
    from trimesh.triangles import points_to_barycentric

    bary = points_to_barycentric(Vs[Fs[tri]], loc)
    Ns = vertex_normals(Vs, Fs)
    P, n = P.copy().reshape(-1, 3), n.copy().reshape(-1, 3)
    P[idx[ray]] = loc
    n[idx[ray]] = _unit_rows(np.einsum("ij,ijk->ik", bary, Ns[Fs[tri]]))
    return P.reshape(covered.shape + (3,)), n.reshape(covered.shape + (3,))


def _occlusion(
    V: np.ndarray, F: np.ndarray, P: np.ndarray, n: np.ndarray, covered: np.ndarray, samples: int
) -> np.ndarray:
    """Ambient occlusion at each covered texel (1 where uncovered): the share of ``samples``
    cosine-weighted rays from its point ``P`` about its normal ``n`` that hit nothing of ``V, F``.
    The directions are one golden-angle spiral on the hemisphere, turned about each texel's normal
    by an angle of a seeded generator: the same image each run."""
    if not 1 <= samples <= 4096:
        raise ValueError(f"occlusion takes 1 to 4096 rays a texel, got {samples}")
    rays = _rays(V, F, "baking occlusion")
    P, N = P[covered], n[covered]
    offset = RAY_OFFSET * float(np.linalg.norm(np.asarray(V).max(axis=0) - np.asarray(V).min(axis=0)))
    i = np.arange(samples) + 0.5
    r, phi = np.sqrt(i / samples), i * np.pi * (3.0 - np.sqrt(5.0))
    local = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - r**2)], axis=1)  # (s, 3), z up
    turn = np.random.default_rng(0).uniform(0.0, 2.0 * np.pi, len(P))
    open_share = np.empty(len(P))
    per = max(1, RAY_CHUNK // samples)
    for a in range(0, len(P), per):
        b = min(a + per, len(P))
        e1, e2 = _frame(N[a:b], turn[a:b])
        D = local[None, :, 0:1] * e1[:, None] + local[None, :, 1:2] * e2[:, None] + local[None, :, 2:3] * N[a:b, None]
        O = np.repeat(P[a:b] + offset * N[a:b], samples, axis=0)
        hit = rays.intersects_any(O, D.reshape(-1, 3))
        open_share[a:b] = 1.0 - hit.reshape(b - a, samples).mean(axis=1)
    out = np.ones(covered.shape)
    out[covered] = open_share
    return out


def _frame(N: np.ndarray, turn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents at each normal, turned about it by ``turn`` radians."""
    t1, t2 = tangent_frame(N)
    c, s = np.cos(turn)[:, None], np.sin(turn)[:, None]
    return c * t1 + s * t2, c * t2 - s * t1


def _resampled(image: np.ndarray, w: int, h: int) -> np.ndarray:
    """``image`` (uint8) at the texel centres of a ``w x h`` grid (:func:`conformap.texture.sample_texture`),
    as floats in [0, 1]."""
    from conformap.texture import sample_texture

    u, v = np.meshgrid((np.arange(w) + 0.5) / w, 1.0 - (np.arange(h) + 0.5) / h)
    rgb = sample_texture(np.asarray(image), np.stack([u.ravel(), v.ravel()], axis=1))
    return rgb.reshape(h, w, 3).astype(float) / 255.0
