"""Which triangle covers each texel of a texture grid, and where in it: the ground of baking.

A texel ``(row, col)`` of a ``height x width`` image has its centre at
``u = (col + 0.5) / width``, ``v = 1 - (row + 0.5) / height`` (row 0 at the top, ``v = 1``, as
:func:`conformap.texture.sample_texture` reads images). Texture coordinates repeat in ``u`` (a
seam copy's ``u`` exceeds 1), so a triangle is drawn where its ``u`` falls modulo 1.

Each triangle's bounding box of texel centres is tested against its barycentric coordinates,
all triangles at once in chunks (numpy only); a texel centre on an edge shared by two triangles
goes to the one it is deeper inside (ties: the lower face number), so the result is the same
each run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from conformap.backend import Backend, resolve_backend

__all__ = ["TexelCover", "rasterise", "dilate", "margin_sources"]

#: Texel-triangle pairs tested at once (memory: about 80 bytes each).
CHUNK_PAIRS = 4_000_000
#: How far outside a triangle (in barycentric units) a texel centre still counts as inside it:
#: rounding on a shared edge must not leave a gap.
EDGE_SLACK = 1e-9


@dataclass(frozen=True)
class TexelCover:
    """The triangle and barycentric coordinates of each texel.

    Attributes
    ----------
    face : (height, width) int array
        The covering triangle, -1 where none covers the texel's centre.
    bary : (height, width, 3) float array
        Its barycentric coordinates there (0 where uncovered).
    """

    face: np.ndarray
    bary: np.ndarray

    @property
    def covered(self) -> np.ndarray:
        """(height, width) bool: the texels some triangle covers."""
        return self.face >= 0

    def interpolate(self, values: np.ndarray, F: np.ndarray, backend: Backend | None = None) -> np.ndarray:
        """Per-vertex ``values`` (k,) or (k, c) at each covered texel, by its barycentric coordinates:
        (height, width) or (height, width, c), 0 where uncovered (a compiled kernel where the
        backend has one, the same sums)."""
        values = np.asarray(values, dtype=float)
        flat = np.ascontiguousarray(values.reshape(len(values), -1))
        kernels = (resolve_backend() if backend is None else backend).faces(self.face.size)
        if kernels is not None:
            out = np.zeros((self.face.size, flat.shape[1]))
            face = np.ascontiguousarray(self.face.ravel(), dtype=np.int64)
            bary = np.ascontiguousarray(self.bary.reshape(-1, 3))
            kernels.texel_values(face, bary, np.ascontiguousarray(F, dtype=np.int64), flat, out)
            return out.reshape(self.face.shape + values.shape[1:])
        covered = self.covered
        f, w = self.face[covered], self.bary[covered]
        corners = np.asarray(F)[f]
        acc = w[:, :1] * flat[corners[:, 0]]
        for k in (1, 2):  # (a corner at a time: no (texels, 3, c) temporary)
            acc += w[:, k : k + 1] * flat[corners[:, k]]
        out = np.zeros(covered.shape + values.shape[1:])
        out[covered] = acc.reshape((-1,) + values.shape[1:])
        return out


def rasterise(
    UV: np.ndarray, F: np.ndarray, size: tuple[int, int], wrap: bool = True, backend: Backend | None = None
) -> TexelCover:
    """The triangle under each texel centre of a ``size = (width, height)`` grid.

    Parameters
    ----------
    UV : (k, 2) float array
        Texture coordinates (``u`` repeating with period 1, ``v`` in [0, 1]).
    F : (m, 3) int array
        Triangles into ``UV``.
    size : (width, height) ints
    wrap : bool
        ``u`` repeats (the latitude/longitude layout); else what lies outside [0, 1] is not drawn.
    backend : Backend, optional
        The compiled kernel (the ``fast`` extra) or numpy, the same texels either way (default:
        :func:`conformap.backend.resolve_backend`'s).

    Returns
    -------
    TexelCover

    Examples
    --------
    >>> UV = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    >>> c = rasterise(UV, np.array([[0, 1, 2], [1, 3, 2]]), (4, 4))
    >>> int(c.covered.sum()), sorted(np.unique(c.face).tolist())
    (16, [0, 1])
    """
    width, height = int(size[0]), int(size[1])
    UV, F = np.asarray(UV, dtype=float), np.ascontiguousarray(F, dtype=np.int64)
    # texel-index coordinates: x = u w - 0.5 (column), y = (1 - v) h - 0.5 (row)
    X = np.stack([UV[:, 0] * width - 0.5, (1.0 - UV[:, 1]) * height - 0.5], axis=1)
    kernels = (resolve_backend() if backend is None else backend).faces(len(F))
    if kernels is not None:
        face, bary, best = np.full(height * width, -1), np.zeros((height * width, 3)), np.full(height * width, -np.inf)
        kernels.rasterise(X, F, width, height, bool(wrap), EDGE_SLACK, face, bary, best)
        return TexelCover(face.reshape(height, width), bary.reshape(height, width, 3))
    P = X[F]  # (m, 3, 2)
    lo, hi = np.ceil(P.min(axis=1)).astype(np.int64), np.floor(P.max(axis=1)).astype(np.int64)
    lo[:, 1], hi[:, 1] = np.maximum(lo[:, 1], 0), np.minimum(hi[:, 1], height - 1)
    if not wrap:
        lo[:, 0], hi[:, 0] = np.maximum(lo[:, 0], 0), np.minimum(hi[:, 0], width - 1)
    nx, ny = np.maximum(hi[:, 0] - lo[:, 0] + 1, 0), np.maximum(hi[:, 1] - lo[:, 1] + 1, 0)
    count = nx * ny
    inverse = _barycentric_inverse(P)
    best = np.full(height * width, -np.inf)
    face = np.full(height * width, -1, dtype=np.int64)
    bary = np.zeros((height * width, 3))
    ends = np.cumsum(count)
    start = 0
    while start < len(F):
        stop = max(int(np.searchsorted(ends, (ends[start - 1] if start else 0) + CHUNK_PAIRS)), start + 1)
        _chunk(np.arange(start, stop), P, lo, nx, count, inverse, width, best, face, bary)
        start = stop
    return TexelCover(face.reshape(height, width), bary.reshape(height, width, 3))


def _barycentric_inverse(P: np.ndarray) -> np.ndarray:
    """Per triangle, the 2 x 2 inverse taking ``x - a`` to its second and third barycentric
    coordinates (zero for a degenerate triangle, which then covers nothing)."""
    E = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)  # (m, 2, 2) columns b - a, c - a
    det = E[:, 0, 0] * E[:, 1, 1] - E[:, 0, 1] * E[:, 1, 0]
    ok = np.abs(det) > 1e-300
    inv = np.zeros_like(E)
    d = np.where(ok, det, 1.0)
    inv[:, 0, 0], inv[:, 0, 1] = E[:, 1, 1] / d, -E[:, 0, 1] / d
    inv[:, 1, 0], inv[:, 1, 1] = -E[:, 1, 0] / d, E[:, 0, 0] / d
    inv[~ok] = np.nan
    return inv


def _chunk(faces, P, lo, nx, count, inverse, width, best, face, bary) -> None:
    """Test every texel centre in the bounding boxes of ``faces`` and keep the deepest cover."""
    reps = count[faces]
    if not reps.sum():
        return
    f = np.repeat(faces, reps)
    k = np.arange(len(f)) - np.repeat(np.cumsum(reps) - reps, reps)
    col = lo[f, 0] + k % nx[f]
    row = lo[f, 1] + k // nx[f]
    d = np.stack([col, row], axis=1) - P[f, 0]
    l12 = np.einsum("kij,kj->ki", inverse[f], d)
    lam = np.column_stack([1.0 - l12.sum(axis=1), l12])
    depth = lam.min(axis=1)
    inside = depth >= -EDGE_SLACK  # (NaN for a degenerate triangle: never)
    f, lam, depth = f[inside], lam[inside], depth[inside]
    texel = row[inside] * width + np.mod(col[inside], width)
    # the deepest cover of each texel in this chunk (ties: the lower face), then against the others
    order = np.lexsort((f, -depth, texel))
    texel, f, lam, depth = texel[order], f[order], lam[order], depth[order]
    first = np.flatnonzero(np.r_[True, texel[1:] != texel[:-1]])
    texel, f, lam, depth = texel[first], f[first], lam[first], depth[first]
    better = (depth > best[texel]) | ((depth == best[texel]) & (f < face[texel]))
    texel = texel[better]
    best[texel], face[texel], bary[texel] = depth[better], f[better], np.clip(lam[better], 0.0, 1.0)


def margin_sources(covered: np.ndarray, margin: int, wrap: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """For each texel, the covered texel whose value it shows: itself where covered, else the
    nearest covered one within ``margin`` texels (the columns wrap, as ``u`` does, if ``wrap``),
    else itself.

    Parameters
    ----------
    covered : (h, w) bool array
    margin : int >= 0
    wrap : bool

    Returns
    -------
    rows, cols : (h, w) int arrays
    """
    from scipy.ndimage import distance_transform_edt

    covered = np.asarray(covered, dtype=bool)
    h, w = covered.shape
    rows, cols = np.indices((h, w))
    if margin <= 0 or covered.all() or not covered.any():
        return rows, cols
    pad = min(int(margin), w) if wrap else 0
    wrapped = np.concatenate([covered[:, w - pad :], covered, covered[:, :pad]], axis=1)
    dist, (r, c) = distance_transform_edt(~wrapped, return_indices=True)
    dist, r, c = dist[:, pad : pad + w], r[:, pad : pad + w], np.mod(c[:, pad : pad + w] - pad, w)
    near = dist <= margin
    return np.where(near, r, rows), np.where(near, c, cols)


def dilate(image: np.ndarray, covered: np.ndarray, margin: int, wrap: bool = True) -> np.ndarray:
    """``image`` with the texels within ``margin`` of the covered ones given the nearest covered
    texel's value (:func:`margin_sources`), so that bilinear filtering and mipmaps across a seam
    read the triangles' colours on either side, not the background.

    Parameters
    ----------
    image : (h, w) or (h, w, c) array
    covered : (h, w) bool array
    margin : int >= 0
    wrap : bool
        The columns wrap (as ``u`` does in the latitude/longitude layout).

    Returns
    -------
    array of ``image``'s shape
    """
    rows, cols = margin_sources(covered, margin, wrap)
    return np.asarray(image)[rows, cols]
