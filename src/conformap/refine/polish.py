"""The worst corners' patches refined on their own, everything outside them held."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from conformap.backend import Backend
from conformap.linalg.laplacian import cotangents
from conformap.mesh.distortion import corner_angles
from conformap.mesh.topology import faces_touching
from conformap.refine.descent import refine_angles
from conformap.refine.preconditioner import PreconditionerSlot
from conformap.refine.spaces import SPHERE, PatchSpace, SphereSpace

#: :func:`polish_worst`: faces whose worst corner is off by more than this many degrees, the
#: patch around them (edge rings), its steps, and how much it may raise the whole map's mean
#: angle error (a share of it) and still be kept. An absolute threshold polishes outliers only:
#: one relative to the map's own worst corner costs most meshes some of their mean.
POLISH_DEGREES = 40.0


POLISH_RINGS = 4


POLISH_STEPS = 20


POLISH_MEAN_SLACK = 1e-3


#: ... and no patch of more than this share of the vertices (that would be a refinement pass).
POLISH_MAX_SHARE = 0.5


@dataclass
class PolishInfo:
    """What :func:`polish_worst` did.

    Attributes
    ----------
    faces : int
        Faces whose worst corner was off by more than the threshold.
    vertices : int
        Free vertices of the patch around them, refined (kept or not; 0 when none was).
    max_before, max_after : float
        The worst corner error in degrees before and after (the same when not kept).
    iterations : int
        Refinement steps taken on the patch.
    kept : bool
        Whether the polished patch was kept (its worst corner lower, the mean about the same).
    seconds : float
    """

    faces: int
    vertices: int
    max_before: float
    max_after: float
    iterations: int
    kept: bool
    seconds: float


def polish_worst(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    threshold: float = POLISH_DEGREES,
    rings: int = POLISH_RINGS,
    iterations: int = POLISH_STEPS,
    theta0: np.ndarray | None = None,
    cot: np.ndarray | None = None,
    space: SphereSpace = SPHERE,
    backend: Backend | None = None,
) -> tuple[np.ndarray, PolishInfo]:
    """Refine the patch around the worst corners alone, everything outside it held.

    A whole-mesh refinement is slow to reach isolated hot spots (triangles squashed where the
    map crowds them, whose neighbours are near flipping and cut every step short), and its
    steps cost a solve over the whole mesh. Here the faces whose worst corner is off by more
    than ``threshold`` degrees, and ``rings`` edge rings around them, are refined on their own
    (:func:`refine_angles` on that patch, its border held, the preconditioner the patch's
    Dirichlet problem), and the result is kept only where the patch's worst corner goes down
    and the whole map's mean angle error rises by at most :data:`POLISH_MEAN_SLACK` of itself.

    Parameters
    ----------
    V : (n, 3) float array, the input surface
    F : (m, 3) int array, outward oriented
    S : (n, 3) float array, a map with no flipped triangle
    threshold : float
        Degrees of corner error above which a face is polished.
    rings : int
        Edge rings of free vertices around those faces.
    iterations : int
        Most refinement steps on the patch.
    theta0, cot : (m, 3) float arrays, optional
        The input's corner angles and their cotangents, when at hand.
    space : SphereSpace, optional
        Where the points move (default the unit sphere): a space whose steps treat each point
        alone, since the patch is refined in its own numbering (not the disk map's
        :class:`~conformap.maps.disk.PlaneSpace`, which names its boundary by the whole mesh's numbers).
    backend : Backend, optional
        What the patch's refinement runs on (default the environment's).

    Returns
    -------
    S2 : (n, 3) float array
        ``S`` with the patch's vertices moved (``S`` itself, not a copy, where nothing was kept).
    info : PolishInfo

    Examples
    --------
    A map of a bumpy sphere with one vertex dragged across a neighbour's triangles: its
    corners there are off by far more than 40 degrees until the patch around them is polished.

    >>> import numpy as np
    >>> from conformap import gallery, sphere_map
    >>> from conformap.mesh.distortion import angle_distortion, flipped_faces
    >>> V, F = gallery.bumpy_sphere(2)
    >>> S = sphere_map(V, F).S
    >>> S[0] = S[0] + 0.8 * (S[F[F[:, 0] == 0][0, 1]] - S[0])
    >>> S[0] /= np.linalg.norm(S[0])
    >>> bool(flipped_faces(S, F).size == 0), bool(angle_distortion(V, S, F).max() > 40)
    (True, True)
    >>> S2, info = polish_worst(V, F, S)
    >>> bool(info.kept), bool(angle_distortion(V, S2, F).max() < 0.5 * info.max_before)
    (True, True)
    """
    t0 = time.perf_counter()
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    theta0 = corner_angles(V, F) if theta0 is None else theta0
    corner_err = np.abs(corner_angles(S, F) - theta0)
    err = corner_err.max(axis=1)
    worst = float(np.degrees(err.max())) if len(err) else 0.0
    bad = err > np.radians(threshold)
    free = np.zeros(len(S), dtype=bool)
    free[F[bad].ravel()] = True
    for _ in range(rings):
        free[F[faces_touching(free, F)].ravel()] = True

    def unchanged(vertices=0, iterations=0):
        return S, PolishInfo(int(bad.sum()), vertices, worst, worst, iterations, False, time.perf_counter() - t0)

    if not bad.any() or free.sum() > POLISH_MAX_SHARE * len(S):
        return unchanged()
    faces = np.flatnonzero(faces_touching(free, F))  # (the faces that can change)
    verts, local = np.unique(F[faces], return_inverse=True)
    Fp, held = local.reshape(-1, 3), ~free[verts]
    cot = cotangents(V, F) if cot is None else cot
    slot = PreconditionerSlot(held=held)
    P, info = refine_angles(
        V[verts],
        Fp,
        S[verts],
        iterations=iterations,
        theta0=theta0[faces],
        cot=cot[faces],
        space=PatchSpace(held, space),
        preconditioner=slot,
        backend=backend,
    )
    after = np.abs(corner_angles(P, Fp) - theta0[faces])
    before = corner_err[faces]
    moved = int((~held).sum())
    if not (after.max() < before.max() and after.sum() - before.sum() <= POLISH_MEAN_SLACK * corner_err.sum()):
        return unchanged(moved, info.iterations)
    T = S.copy()
    T[verts[~held]] = P[~held]
    rest = np.delete(err, faces)
    best = float(np.degrees(max(after.max(), rest.max() if rest.size else 0.0)))
    return T, PolishInfo(int(bad.sum()), moved, worst, best, info.iterations, True, time.perf_counter() - t0)
