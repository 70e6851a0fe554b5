"""Repair a triangle mesh, only when asked: every change counted, every output vertex traced to its input.

:func:`repair_mesh` merges duplicate vertices (within a tolerance relative to the mesh's size),
drops faces that cannot be part of a surface (indices out of range, vertices with NaN or inf
coordinates, repeated indices, zero area, duplicates), detaches faces beyond the second at
non-manifold edges (fins first), makes each piece's orientation consistent, splits pinched vertices (one copy
per extra fan) and drops vertices no face uses; on request it keeps only the largest piece. The
output keeps the input's vertices in their order (merged ones by their first), the copies of
split vertices after them, and ``vertex_map`` names the input vertex of every output vertex.

Measured first (``benchmarks/repair_libraries.py``): trimesh (merge, degenerate and duplicate
faces, winding) leaves the pinched cow invalid; pymeshfix makes it valid by deleting 177 of its
2903 vertices and 356 faces, fills holes unasked and turns a triangle soup of spot into one
triangle; pymeshlab (GPL, a large wheel) splits the pinch but returns no index map and
reorders when it drops vertices. Each step here is a few vectorised numpy and scipy calls, so
the index map comes for free.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from conformap._exceptions import NotTriangleMeshError
from conformap.backend import resolve_backend
from conformap.mesh.checks import as_mesh_arrays
from conformap.mesh.geometry import unit_scale, zero_area_faces
from conformap.mesh.topology import (
    component_labels,
    edges,
    face_components,
    first_same_face,
    half_edge_pairs,
    split_fans,
)

__all__ = ["RepairReport", "repair_mesh", "require_faces", "MERGE_TOLERANCE"]

#: Vertices closer than this times the bounding box's diagonal are merged by default.
MERGE_TOLERANCE = 1e-9


@dataclass
class RepairReport:
    """What :func:`repair_mesh` changed, in counts; ``lines()`` says it in words."""

    vertices_in: int = 0
    faces_in: int = 0
    merged_vertices: int = 0
    out_of_range_faces: int = 0
    nonfinite_faces: int = 0
    repeated_index_faces: int = 0
    zero_area_faces: int = 0
    duplicate_faces: int = 0
    nonmanifold_edge_faces: int = 0
    reoriented_faces: int = 0
    nonorientable_pieces: int = 0
    split_vertices: int = 0
    vertex_copies: int = 0
    unreferenced_vertices: int = 0
    removed_pieces: int = 0
    removed_piece_faces: int = 0
    opened_edges: int = 0
    vertices_out: int = 0
    faces_out: int = 0
    tolerance: float = 0.0
    changes: list[str] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return bool(self.lines())

    def _said(self) -> list[tuple[int, str, bool]]:
        """Each kind of change: its count, its words, and whether it dropped input faces."""
        return [
            (
                self.merged_vertices,
                f"merged {self.merged_vertices} duplicate vertices (closer than {self.tolerance:.3g})",
                False,
            ),
            (
                self.out_of_range_faces,
                f"dropped {self.out_of_range_faces} faces with vertex indices out of range",
                True,
            ),
            (
                self.nonfinite_faces,
                f"dropped {self.nonfinite_faces} faces on vertices with NaN or inf coordinates",
                True,
            ),
            (self.repeated_index_faces, f"dropped {self.repeated_index_faces} faces repeating a vertex", True),
            (self.zero_area_faces, f"dropped {self.zero_area_faces} faces of zero area", True),
            (self.duplicate_faces, f"dropped {self.duplicate_faces} duplicate faces", True),
            (
                self.nonmanifold_edge_faces,
                f"dropped {self.nonmanifold_edge_faces} faces at edges shared by more than two (fins first)",
                True,
            ),
            (
                self.reoriented_faces,
                f"reversed {self.reoriented_faces} faces to orient each piece consistently",
                False,
            ),
            (
                self.nonorientable_pieces,
                f"{self.nonorientable_pieces} pieces are not orientable (left as they were)",
                False,
            ),
            (
                self.split_vertices,
                f"split {self.split_vertices} pinched vertices ({self.vertex_copies} copies added after the input's)",
                False,
            ),
            (
                self.opened_edges,
                f"the faces dropped opened {self.opened_edges} boundary edges (holes; --fill-holes closes them)",
                False,
            ),
            (self.unreferenced_vertices, f"dropped {self.unreferenced_vertices} vertices that no face uses", False),
            (
                self.removed_pieces,
                f"dropped {self.removed_pieces} pieces other than the largest ({self.removed_piece_faces} faces)",
                True,
            ),
        ]

    def lines(self) -> list[str]:
        """One line per kind of change made (none for a mesh left as it was)."""
        return [text for count, text, _ in self._said() if count]

    def dropped_faces(self) -> list[str]:
        """The lines of the changes that dropped input faces (what may open holes)."""
        return [text for count, text, drops in self._said() if count and drops]

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k != "changes"}
        d["changes"] = self.lines()
        return d


def _merge(V: np.ndarray, tol: float) -> np.ndarray:
    """Each vertex's representative (the first of its cluster of points within ``tol``), (n,) int."""
    n = len(V)
    finite = np.all(np.isfinite(V), axis=1)
    rep = np.arange(n)
    idx = np.flatnonzero(finite)
    if tol > 0:
        from scipy.spatial import cKDTree

        pairs = cKDTree(V[idx]).query_pairs(tol, output_type="ndarray")
        lab = component_labels(pairs[:, 0], pairs[:, 1], len(idx), resolve_backend().points(len(idx)))
    else:
        lab = np.unique(V[idx], axis=0, return_inverse=True)[1].ravel()
    first = np.full(lab.max() + 1 if len(lab) else 0, len(idx))
    np.minimum.at(first, lab, np.arange(len(idx)))
    rep[idx] = idx[first[lab]]
    return rep


def _free_edges(F: np.ndarray, n: int) -> np.ndarray:
    """The edges of ``F`` that one face alone uses, as sorted keys ``lo * n + hi``."""
    if not len(F):
        return np.zeros(0, np.int64)
    E, _, count = edges(F)
    return np.sort(E[count == 1, 0] * np.int64(n) + E[count == 1, 1])


def _drop_nonmanifold_edge_faces(F: np.ndarray) -> np.ndarray:
    """Mask of faces to keep: at an edge with more than two faces, the two with the fewest free edges.

    A fin (a stray face on a surface's edge) has free edges of its own where the surface's faces
    have none, so the surface is kept whole; among faces alike, the first by index stay.
    """
    keep = np.ones(len(F), bool)
    while True:
        Fk = F[keep]
        _, he_edge, count = edges(Fk)
        bad = count[he_edge] > 2  # (per half-edge)
        if not bad.any():
            return keep
        free = (count[he_edge] == 1).reshape(-1, 3).sum(axis=1)  # (each face's edges no other face shares)
        face = np.arange(len(he_edge)) // 3
        # rank of each half-edge among those of its edge, by its face's free edges, then index
        order = np.lexsort((face, free[face], he_edge))
        starts = np.concatenate([[0], np.cumsum(count)[:-1]])
        rank = np.empty(len(he_edge), np.int64)
        rank[order] = np.arange(len(he_edge)) - starts[he_edge[order]]
        drop_local = np.unique(np.flatnonzero(bad & (rank >= 2)) // 3)
        keep[np.flatnonzero(keep)[drop_local]] = False


def _orient(F: np.ndarray) -> tuple[np.ndarray, int, int]:
    """``F`` with faces reversed so that each piece is consistently oriented; reversed and non-orientable counts.

    The faces and their two orientations make a doubled graph: neighbours across an edge they
    use in opposite directions link like orientations, neighbours that use it in the same
    direction link opposite ones. A piece is orientable when a face's two orientations fall in
    different components; then each face takes the orientation linked to the piece's first face's,
    and the piece is turned as a whole if that reverses most of its faces (fewest changes).
    """
    m = len(F)
    two, h1, h2, same = half_edge_pairs(F)
    f1, f2 = h1 // 3, h2 // 3
    rows = np.concatenate([f1, f1 + m])
    cols = np.concatenate([np.where(same, f2 + m, f2), np.where(same, f2, f2 + m)])
    lab = component_labels(rows, cols, 2 * m, resolve_backend().faces(m))
    piece = component_labels(f1, f2, m, resolve_backend().faces(m))
    first = np.full(piece.max() + 1, m)
    np.minimum.at(first, piece, np.arange(m))
    root = first[piece]
    orientable = lab[root] != lab[root + m]
    flip = orientable & (lab[np.arange(m)] != lab[root])
    # per piece, keep the majority's orientation
    flips_per_piece = np.bincount(piece, flip, piece.max() + 1)
    sizes = np.bincount(piece, minlength=piece.max() + 1)
    turn = flips_per_piece > sizes / 2
    flip = np.where(orientable, flip ^ turn[piece], False)
    out = np.where(flip[:, None], F[:, [0, 2, 1]], F)
    return out, int(flip.sum()), int(np.unique(piece[~orientable]).size)


def repair_mesh(
    V: Any, F: Any, *, tolerance: float = MERGE_TOLERANCE, largest_only: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, RepairReport]:
    """Repair a triangle mesh and say what changed.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    tolerance : float
        Merge vertices closer than this times the bounding box's diagonal (0: only identical ones).
    largest_only : bool
        Keep only the largest connected piece (by faces).

    Returns
    -------
    V2 : (k, 3) float array
    F2 : (f, 3) int array
    vertex_map : (k,) int array
        The input vertex of each output vertex (increasing, then the split copies' originals).
    report : RepairReport

    Raises
    ------
    NotTriangleMeshError
        For arrays that are not a triangle mesh at all (wrong shapes or types, no vertex or face).

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery, validate
    >>> V, F = gallery.icosphere(1)
    >>> V2 = np.concatenate([V, V[F[-1]]])                     # the last face's vertices again
    >>> F2 = np.concatenate([F[:-1], [[42, 43, 44]], F[:1]])   # the face on the copies, a repeated face
    >>> W, G, vmap, rep = repair_mesh(V2, F2)
    >>> rep.lines()
    ['merged 3 duplicate vertices (closer than 3.46e-09)', 'dropped 1 duplicate faces']
    >>> validate(W, G).valid, bool(np.array_equal(W, V2[vmap]))
    (True, True)
    """
    V, F = as_mesh_arrays(V, F)
    n = len(V)
    rep = RepairReport(vertices_in=n, faces_in=len(F))
    in_range = (F >= 0) & (F < n)
    given = np.where(in_range, F, n)  # (every face as given, for the edges it used; n: a vertex out of range)
    inside = np.all(in_range, axis=1)
    rep.out_of_range_faces = int((~inside).sum())
    F = F[inside]
    finite = np.all(np.isfinite(V), axis=1)
    ok = finite[F].all(axis=1)
    rep.nonfinite_faces = int((~ok).sum())
    F = F[ok]
    Vu = unit_scale(np.where(finite[:, None], V, 0.0))  # (exact powers of two: no overflow at 1e300)
    rp = np.arange(n)
    if finite.any():
        diag = float(np.linalg.norm(np.ptp(Vu[finite], axis=0)))
        with np.errstate(over="ignore"):
            rep.tolerance = tolerance * float(np.linalg.norm(np.ptp(V[finite], axis=0)))
        rp = _merge(Vu, tolerance * diag)
    used_before = np.unique(F)
    rep.merged_vertices = int(np.count_nonzero(rp[used_before] != used_before))
    F = rp[F]
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    rep.repeated_index_faces = int(repeated.sum())
    F = F[~repeated]
    zero = zero_area_faces(Vu, F) if len(F) else np.zeros(0, bool)
    rep.zero_area_faces = int(zero.sum())
    F = F[~zero]
    keep = first_same_face(F) == np.arange(len(F))  # (the first of each set of faces on the same vertices)
    rep.duplicate_faces = int((~keep).sum())
    F = F[keep]
    keep = _drop_nonmanifold_edge_faces(F) if len(F) else np.zeros(0, bool)
    rep.nonmanifold_edge_faces = int((~keep).sum())
    F = F[keep]
    free_before = _free_edges(np.append(rp, n)[given], n + 1)
    rep.opened_edges = int(np.setdiff1d(_free_edges(F, n + 1), free_before, assume_unique=True).size)
    if len(F):
        F, rep.reoriented_faces, rep.nonorientable_pieces = _orient(F)
    F, originals = split_fans(F, n)
    rep.split_vertices, rep.vertex_copies = int(np.unique(originals).size), len(originals)
    if largest_only and len(F):
        piece, sizes = face_components(F, n + len(originals))
        rep.removed_pieces, rep.removed_piece_faces = len(sizes) - 1, int((piece != 0).sum())
        F = F[piece == 0]
    used = np.zeros(n + len(originals), bool)
    used[F.ravel()] = True
    merged_away = np.zeros(n, bool)
    merged_away[used_before] = rp[used_before] != used_before  # (counted as merged)
    rep.unreferenced_vertices = int((~used[:n] & ~merged_away).sum())
    vertex_map = np.concatenate([np.arange(n), originals])[used]
    new = np.full(len(used), -1, np.int64)
    new[used] = np.arange(int(used.sum()))
    F2 = new[F]
    rep.vertices_out, rep.faces_out = len(vertex_map), len(F2)
    return V[vertex_map], F2, vertex_map, rep


def require_faces(F: np.ndarray, report: RepairReport) -> None:
    """Raise when a repair left no face: there is nothing to write or map, and the report says why.

    Raises
    ------
    NotTriangleMeshError
        Naming every change that emptied the mesh.
    """
    if not len(F):
        raise NotTriangleMeshError(f"the repair left no face: {'; '.join(report.lines())}")
