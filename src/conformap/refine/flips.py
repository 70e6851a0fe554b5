"""Untangling flipped triangles by re-solving growing patches with positive weights (Tutte)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from conformap.backend import Backend, resolve_backend
from conformap.linalg.laplacian import cotangents, edge_weight_laplacian
from conformap.linalg.solve import solve_dirichlet
from conformap.mesh.distortion import flipped_faces
from conformap.mesh.projection import inverse_stereographic, rotation_to_south, sphere_to_plane
from conformap.mesh.topology import component_labels, faces_touching
from conformap.refine.preconditioner import WEIGHT_CAP, WEIGHT_FLOOR


@dataclass
class RepairInfo:
    """What :func:`repair_flips` did.

    Attributes
    ----------
    flipped_before, flipped_after : int
        Flipped triangles before and after.
    rings : int
        Size of the last patches tried, in edge rings around the flipped triangles.
    patch_vertices : int
        Vertices re-solved in the last round.
    seconds : float
    """

    flipped_before: int
    flipped_after: int
    rings: int
    patch_vertices: int
    seconds: float


def repair_flips(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    max_rings: int = 64,
    weight_floor: float = WEIGHT_FLOOR,
    backend: Backend | None = None,
) -> tuple[np.ndarray, RepairInfo]:
    """Untangle flipped triangles by re-solving a growing patch around them.

    Each connected patch (the vertices within ``k`` edge rings of flipped triangles,
    for ``k`` = 1, 2, 4, ... until fewer triangles are flipped) is rotated so its centre
    sits at the south pole, where the stereographic chart keeps full precision, and
    its vertices are replaced by the harmonic interpolation of the fixed patch border
    with cotangent weights clamped to ``weight_floor``. Positive weights cannot fold a
    disk with a convex border (Tutte, Floater); rounds repeat around whatever flips
    remain, and the result says how many are left.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array of unit vectors
    max_rings : int
        Largest patch tried.
    weight_floor : float
        Smallest cotangent weight in the patch.
    backend : Backend, optional
        What the patches' solves run on (default the environment's).

    Returns
    -------
    S2 : (n, 3) float array of unit vectors
    info : RepairInfo
    """
    t0 = time.perf_counter()
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    S = np.array(S, dtype=float)
    backend = resolve_backend() if backend is None else backend
    flipped = flipped_faces(S, F)
    before = int(flipped.size)
    if before == 0:
        return S, RepairInfo(0, 0, 0, 0, time.perf_counter() - t0)
    # Everything below works on the faces around the patches only, never the whole mesh's
    # clamped Laplacian.
    best, best_count, rings, patch_size = S, before, 0, 0
    for _ in range(16):  # rounds: each re-solves patches around the flips still left
        improved = False
        k = 1
        while k <= max_rings:
            trial, size, faces = _resolve_patches(V, S if not improved else best, F, flipped, k, weight_floor, backend)
            if trial is None:
                break
            left = faces[flipped_faces(trial, F[faces])]  # (only the patches' faces moved; every flip is one)
            rings, patch_size = k, size
            if left.size < best_count:
                best, best_count, improved, best_left = trial, int(left.size), True, left
                break
            k *= 2
        if not improved or best_count == 0:
            break
        S, flipped = best, best_left
    return best, RepairInfo(before, best_count, rings, patch_size, time.perf_counter() - t0)


def _resolve_patches(V, S, F, flipped, k, weight_floor, backend: Backend):
    """Re-solve every connected patch of the ``k``-ring around ``flipped`` in its own chart.

    Returns the new points, the number of vertices re-solved and the faces that touch them
    (sorted), or ``(None, 0, None)`` when the patches would cover almost the whole mesh.
    """
    n = len(S)
    mask = np.zeros(n, dtype=bool)
    mask[F[flipped].ravel()] = True
    for _ in range(k):
        mask[F[faces_touching(mask, F)].ravel()] = True
    if mask.sum() > n - 3:
        return None, 0, None
    faces = np.flatnonzero(faces_touching(mask, F))
    verts, local = np.unique(F[faces], return_inverse=True)
    # Clamped both ways: no negative weight (those can fold) and no huge one (slivers would dominate).
    w = np.clip(cotangents(V, F[faces]), weight_floor, WEIGHT_CAP) / 2.0
    L = edge_weight_laplacian(local.reshape(-1, 3), w, len(verts))  # (every edge at a patch vertex, whole)
    inner = np.flatnonzero(mask[verts])
    sub = L[inner][:, inner].tocoo()
    label = component_labels(sub.row, sub.col, len(inner), backend.points(len(inner)))
    trial = S.copy()
    for c in range(label.max() + 1):
        part = inner[label == c]
        row = L[part]
        border = np.setdiff1d(row.indices, inner)  # (its fixed neighbours)
        # A chart centred on the patch: the stereographic plane keeps full precision there.
        centre = S[verts[part]].sum(axis=0)
        R = rotation_to_south(centre / np.linalg.norm(centre))
        w_border = sphere_to_plane(S[verts[border]] @ R.T)
        patch = np.concatenate([part, border])
        z, _ = solve_dirichlet(L[patch][:, patch], np.arange(len(part), len(patch)), w_border, backend=backend)
        u = inverse_stereographic(z[: len(part)]) @ R
        trial[verts[part]] = u / np.linalg.norm(u, axis=1, keepdims=True)
    return trial, int(inner.size), faces
