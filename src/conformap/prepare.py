"""Make a map possible, only when asked: close holes, pick connected pieces, leave out stray vertices.

A nearly closed scan (a few holes), a mesh of several pieces, or one with vertices that no
face uses is rejected by :func:`conformap.validate`, each with the option that helps. These are
those options: :func:`pieces` cuts the mesh into the :class:`Piece` s to map (``component``),
drops unreferenced vertices and closes holes (:func:`fill_holes`). Each piece keeps its input
vertices in the input's order, followed by the vertices holes were closed with, and says which
input vertex each of its own is (``vertices``), so every output can be traced back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ._exceptions import NonManifoldVertexError, OptionError
from .checks import check_arrays
from .geometry import boundary_loops, edges

__all__ = ["Piece", "FilledHole", "fill_holes", "pieces", "boundary_loop_count", "COMPONENT_CHOICES"]

#: ``component=`` words (or give a piece's number, 0 the largest).
COMPONENT_CHOICES = ("largest", "all")


@dataclass(frozen=True)
class FilledHole:
    """One hole closed by :func:`fill_holes`: its boundary edges and the vertex added at its centre."""

    edges: int
    vertex: int
    first_vertex: int


@dataclass
class Piece:
    """A part of the user's mesh, ready to map.

    Attributes
    ----------
    V : (k + h, 3) float array
        The piece's input vertices, in the input's order, then ``h`` added by :func:`fill_holes`.
    F : (f, 3) int array
        Its faces, into ``V`` (the input's faces, then those closing holes).
    vertices : (k,) int array
        The input index of each of the first ``k`` vertices.
    n_faces_input : int
        The first ``n_faces_input`` faces of ``F`` are the input's (``F_input``).
    label : str
        ``""`` for the whole mesh, else e.g. ``"component 1 of 3"``.
    number : int or None
        The component's number (0 the largest), None for the whole mesh.
    holes : list of FilledHole
    notes : list of str
        What was left out or added, one line each.
    faces_changed : bool
        The input's faces were changed (by a repair) even if every vertex is kept.
    """

    V: np.ndarray
    F: np.ndarray
    vertices: np.ndarray
    n_faces_input: int
    label: str = ""
    number: int | None = None
    holes: list[FilledHole] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    faces_changed: bool = False

    @property
    def n_input_vertices(self) -> int:
        return len(self.vertices)

    @property
    def F_input(self) -> np.ndarray:
        """The piece's faces from the input (no hole's), into its first ``k`` vertices."""
        return self.F[: self.n_faces_input]

    def is_whole(self, n: int) -> bool:
        """True when the piece is the whole input (all ``n`` vertices, in order, its faces) with nothing added."""
        return (
            not self.holes
            and not self.faces_changed
            and len(self.vertices) == n
            and bool(np.all(self.vertices == np.arange(n)))
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "number": self.number,
            "input_vertices": int(len(self.vertices)),
            "faces": int(self.n_faces_input),
            "holes_filled": [{"edges": h.edges, "vertex": h.vertex} for h in self.holes],
            "notes": list(self.notes),
        }


def fill_holes(
    V: np.ndarray, F: np.ndarray, max_edges: int | None = None, keep: int = 0
) -> tuple[np.ndarray, np.ndarray, list[FilledHole]]:
    """Close boundary loops, each by a fan of triangles around a vertex added at its centroid.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, consistently oriented, without pinched boundary vertices
    max_edges : int, optional
        Close only loops of at most this many edges (default: every loop).
    keep : int
        Leave the ``keep`` largest loops open (1 for a disk map).

    Returns
    -------
    V2 : (n + h, 3) float array
        ``V`` then the ``h`` added vertices (each at its loop's centroid, weighted by edge length).
    F2 : (m + f, 3) int array
        ``F`` then the fans, oriented as their neighbours.
    holes : list of FilledHole

    Raises
    ------
    NonManifoldVertexError
        If a vertex lies on the boundary twice (a pinch), where a loop is not defined.

    Examples
    --------
    >>> from conformap import gallery
    >>> from conformap.checks import validate
    >>> V, F = gallery.holed_sphere(2, holes=3)
    >>> V2, F2, holes = fill_holes(V, F)
    >>> len(holes), len(V2) - len(V), validate(V2, F2).valid
    (3, 3, True)
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)
    _, he_edge, count = edges(F)
    src = F.ravel()[count[he_edge] == 1]
    twice = np.flatnonzero(np.bincount(src, minlength=len(V)) > 1)
    if twice.size:
        raise NonManifoldVertexError(
            f"{twice.size} vertices lie on the boundary more than once (first: {', '.join(map(str, twice[:5]))}): "
            "holes touching at a vertex cannot be closed one by one; split those vertices first (conformap repair)"
        )
    newV, newF, holes = [V], [F], []
    n = len(V)
    for loop in boundary_loops(F)[keep:]:
        if max_edges is not None and len(loop) > max_edges:
            continue
        nxt = np.roll(loop, -1)
        seg = np.linalg.norm(V[nxt] - V[loop], axis=1)
        w = seg + np.roll(seg, 1)  # each vertex weighs its two edges
        c = n + len(holes)
        newV.append(((w @ V[loop]) / w.sum())[None])
        newF.append(np.stack([nxt, loop, np.full(len(loop), c)], axis=1))  # reversed boundary half-edges
        holes.append(FilledHole(len(loop), c, int(loop[0])))
    return np.concatenate(newV), np.concatenate(newF), holes


def boundary_loop_count(F: np.ndarray) -> int:
    """How many loops the boundary edges form (components of the boundary graph; any mesh).

    Examples
    --------
    >>> from conformap import gallery
    >>> boundary_loop_count(gallery.holed_sphere(2, holes=3)[1]), boundary_loop_count(gallery.icosphere(1)[1])
    (3, 0)
    """
    F = np.asarray(F, dtype=np.int64)
    E, _, count = edges(F)
    Eb = E[count == 1]
    if not len(Eb):
        return 0
    n = int(F.max()) + 1
    g = sp.coo_matrix((np.ones(len(Eb)), (Eb[:, 0], Eb[:, 1])), shape=(n, n))
    lab = connected_components(g, directed=False)[1]
    return int(np.unique(lab[Eb[:, 0]]).size)


def _component_labels(F: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each face's component (largest first, by faces; ties by first face) and the faces per component."""
    E = edges(F)[0]
    g = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    vlab = connected_components(g, directed=False)[1]
    flab = vlab[F[:, 0]]
    labels, first, sizes = np.unique(flab, return_index=True, return_counts=True)
    order = np.lexsort((first, -sizes))  # largest first, then by the first face
    rank = np.empty(len(labels), np.int64)
    rank[order] = np.arange(len(labels))
    return rank[np.searchsorted(labels, flab)], sizes[order]


def _parse_component(component: Any, count: int) -> list[int]:
    if component is None or component == "all":
        return list(range(count))
    if component == "largest":
        return [0]
    if isinstance(component, (bool, np.bool_)) or not isinstance(component, (int, np.integer, str)):
        raise OptionError(f"component must be 'largest', 'all' or a piece's number, got {component!r}")
    try:
        k = int(component)
    except ValueError:
        raise OptionError(f"component must be 'largest', 'all' or a piece's number, got {component!r}") from None
    if not 0 <= k < count:
        raise OptionError(
            f"component {k} does not exist: the mesh has {count} (0 the largest, {count - 1} the smallest)"
        )
    return [k]


def pieces(
    V: Any, F: Any, *, component: Any = None, fill: bool = False, max_hole_edges: int | None = None,
    keep_loops: int = 0,
) -> list[Piece]:  # fmt: skip
    """The pieces of a mesh to map, after the options that make a map possible.

    With neither ``component`` nor ``fill`` the whole mesh is one piece, untouched (its checks
    then say what is wrong). Otherwise vertices that no face uses are left out, ``component``
    picks the connected pieces (``"largest"``, ``"all"`` or a number, 0 the largest by faces)
    and ``fill`` closes each piece's holes (:func:`fill_holes`).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    component : {"largest", "all"} or int, optional
    fill : bool
        Close holes.
    max_hole_edges : int, optional
        Only holes of at most this many edges.
    keep_loops : int
        Leave this many of each piece's largest loops open (1 for a disk map).

    Returns
    -------
    list of Piece
        Largest first.

    Raises
    ------
    NotTriangleMeshError, FaceIndexError
        With ``component`` or ``fill``, for arrays no piece can be cut from.
    OptionError
        For a ``component`` that does not exist.

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.two_spheres(1)
    >>> [(p.label, len(p.vertices)) for p in pieces(V, F, component="all")]
    [('component 0 of 2', 42), ('component 1 of 2', 42)]
    """
    if component is None and not fill:
        V, F = np.asarray(V), np.asarray(F)
        return [Piece(V, F, np.arange(len(V)), len(F))]  # (untouched: the map's checks say what is wrong)
    V, F = check_arrays(V, F)
    n = len(V)
    flab, sizes = _component_labels(F, n)
    chosen = _parse_component(component, len(sizes))
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    common = []
    if not used.all():
        common.append(f"left out {int((~used).sum())} vertices that belong to no face (first: "
                      f"{', '.join(map(str, np.flatnonzero(~used)[:5]))})")  # fmt: skip
    if component is not None and len(chosen) < len(sizes):
        left = [k for k in range(len(sizes)) if k not in chosen]
        common.append(f"left out {len(left)} of {len(sizes)} components ({int(sizes[left].sum())} faces; "
                      f"faces per component, largest first: {sizes.tolist()[:8]})")  # fmt: skip
    out = []
    for k in chosen:
        faces = np.flatnonzero(flab == k)
        verts, Fp = np.unique(F[faces], return_inverse=True)  # (sorted: the input's order kept)
        Fp = Fp.reshape(-1, 3)
        Vp, Fp2, holes = fill_holes(V[verts], Fp, max_hole_edges, keep_loops) if fill else (V[verts], Fp, [])
        notes = list(common)
        if holes:
            sizes_ = [h.edges for h in holes][:8]
            notes.append(f"closed {len(holes)} holes ({sum(h.edges for h in holes)} boundary edges; edges per hole: "
                         f"{sizes_}) with {len(holes)} added vertices, left out of the output")  # fmt: skip
        label = f"component {k} of {len(sizes)}" if component is not None else ""
        out.append(Piece(Vp, Fp2, verts, len(Fp), label, k if component is not None else None, holes, notes))
    return out
