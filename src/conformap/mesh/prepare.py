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

from conformap._exceptions import GenusError, NonManifoldVertexError, OptionError
from conformap._numeric import fixed_sample
from conformap.mesh.checks import check_arrays
from conformap.mesh.topology import (
    boundary_loop_sizes,
    boundary_loops,
    edges,
    face_components,
    half_edge_pairs,
    split_fans,
)

__all__ = [
    "Piece",
    "FilledHole",
    "Handle",
    "fill_holes",
    "remove_handles",
    "cut_handles",
    "shortest_handle_loop",
    "pieces",
    "boundary_loop_count",
    "COMPONENT_CHOICES",
    "HANDLE_SIZE",
]

#: ``remove_handles``'s default: loops around a handle up to this share of the bounding box's diagonal.
HANDLE_SIZE = 0.05
#: Roots from which :func:`shortest_handle_loop` grows its shortest-path trees.
HANDLE_ROOTS = 24

#: ``component=`` words (or give a piece's number, 0 the largest).
COMPONENT_CHOICES = ("largest", "all")


@dataclass(frozen=True)
class FilledHole:
    """One hole closed by :func:`fill_holes`: its boundary edges and the vertex added at its centre."""

    edges: int
    vertex: int
    first_vertex: int


@dataclass(frozen=True)
class Handle:
    """One handle cut by :func:`remove_handles`: its loop's length (relative to the bounding box's
    diagonal), its vertices, and the first of them (a piece vertex)."""

    length: float
    vertices: int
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
    handles : list of Handle
        Tiny handles cut (:func:`remove_handles`).
    extra : (h,) int array
        For each vertex after the first ``k``: the piece vertex it is a copy of (a handle's cut),
        or -1 for a new one (a hole's or a cap's centre).
    handles_left : str
        Why handles are left after :func:`remove_handles` was asked for ("" when none is).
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
    handles: list[Handle] = field(default_factory=list)
    extra: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    handles_left: str = ""

    def per_vertex(self, values: np.ndarray | None) -> np.ndarray | None:
        """Per-vertex ``values`` of the input as the piece's (None for None): a cut's copy takes its
        vertex's, an added vertex the mean of its neighbours'."""
        if values is None:
            return None
        k = len(self.vertices)
        out = np.empty(len(self.V))
        out[:k] = values[self.vertices]
        copies = np.flatnonzero(self.extra >= 0)
        out[k + copies] = out[self.extra[copies]]
        for j in k + np.flatnonzero(self.extra < 0):
            ring = np.unique(self.F[np.any(self.F == j, axis=1)])
            ring = ring[(ring < k) | (self.extra[np.maximum(ring - k, 0)] >= 0)]
            out[j] = out[ring].mean()
        return out

    @property
    def n_input_vertices(self) -> int:
        return len(self.vertices)

    @property
    def F_input(self) -> np.ndarray:
        """The piece's faces from the input (no hole's), as mapped: a handle's cut copies included."""
        return self.F[: self.n_faces_input]

    @property
    def F_output(self) -> np.ndarray:
        """The input's faces of the piece into its first ``k`` vertices (cut copies put back)."""
        k = len(self.vertices)
        extra = np.where(self.extra >= 0, self.extra, 0)  # (centres are in no input face)
        return np.concatenate([np.arange(k), extra])[self.F_input]

    def is_whole(self, n: int) -> bool:
        """True when the piece is the whole input (all ``n`` vertices, in order, its faces) with nothing added."""
        return (
            not self.holes
            and not self.handles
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
            "handles_cut": [{"length": h.length, "vertices": h.vertices} for h in self.handles],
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
    >>> from conformap.mesh.checks import validate
    >>> V, F = gallery.holed_sphere(2, holes=3)
    >>> V2, F2, holes = fill_holes(V, F)
    >>> len(holes), len(V2) - len(V), validate(V2, F2).valid
    (3, 3, True)
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)
    edge_data = edges(F)
    _, he_edge, count = edge_data
    src = F.ravel()[count[he_edge] == 1]
    twice = np.flatnonzero(np.bincount(src, minlength=len(V)) > 1)
    if twice.size:
        raise NonManifoldVertexError(
            f"{twice.size} vertices lie on the boundary more than once (first: {', '.join(map(str, twice[:5]))}): "
            "holes touching at a vertex cannot be closed one by one; split those vertices first (conformap repair)"
        )
    newV, newF, holes = [V], [F], []
    n = len(V)
    for loop in boundary_loops(F, edge_data)[keep:]:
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


def _tree_cotree_loops(V, F, E, he_edge, lengths, root):
    """The cycles a tree-cotree decomposition rooted at ``root`` leaves: (cycle length, vertex list) each.

    Shortest paths from ``root`` (tree), a spanning tree of the dual graph on the other edges,
    heaviest loops first (cotree, Erickson and Whittlesey's greedy system); each edge in neither
    closes one non-separating cycle: the two tree paths from its ends to where they meet.
    """
    from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

    n, m = len(V), len(F)
    g = sp.coo_matrix((lengths, (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    dist, pred = dijkstra(g, directed=False, indices=root, return_predecessors=True)
    child = np.flatnonzero(pred >= 0)
    lo, hi = np.minimum(child, pred[child]), np.maximum(child, pred[child])
    key = E[:, 0] * np.int64(n) + E[:, 1]
    in_tree = np.zeros(len(E), bool)
    in_tree[np.searchsorted(key, lo * np.int64(n) + hi)] = True
    # the dual edge of every edge not in the tree, weighted by the loop it would close
    order = np.argsort(he_edge, kind="stable")
    f1, f2 = order[0::2] // 3, order[1::2] // 3  # (closed manifold: two half-edges per edge, in edge order)
    loop_len = dist[E[:, 0]] + dist[E[:, 1]] + lengths
    free = np.flatnonzero(~in_tree)
    w = loop_len.max() + 1.0 - loop_len[free]  # positive, heaviest loop lightest: a maximum spanning tree
    dual = sp.coo_matrix((w, (f1[free], f2[free])), shape=(m, m)).tocsr()
    cot = minimum_spanning_tree(dual).tocoo()
    in_cotree = np.zeros(len(E), bool)
    pair_key = np.minimum(f1[free], f2[free]) * np.int64(m) + np.maximum(f1[free], f2[free])
    cot_key = np.minimum(cot.row, cot.col) * np.int64(m) + np.maximum(cot.row, cot.col)
    in_cotree[free[np.isin(pair_key, cot_key)]] = True
    loops = []
    for e in np.flatnonzero(~in_tree & ~in_cotree):
        a, b = int(E[e, 0]), int(E[e, 1])
        up_a, up_b = [a], [b]
        while up_a[-1] != root:
            up_a.append(int(pred[up_a[-1]]))
        while up_b[-1] != root:
            up_b.append(int(pred[up_b[-1]]))
        while len(up_a) > 1 and len(up_b) > 1 and up_a[-2] == up_b[-2]:  # drop the shared tail to the root
            up_a.pop()
            up_b.pop()
        cycle = up_a + up_b[-2::-1]  # a .. meeting point .. b, then the edge b - a closes it
        loops.append((float(loop_len[e] - 2.0 * dist[up_a[-1]]), cycle))
    return loops


def shortest_handle_loop(V: np.ndarray, F: np.ndarray, roots: int = HANDLE_ROOTS) -> tuple[float, list[int]] | None:
    """The shortest non-separating edge cycle found from ``roots`` tree-cotree roots, or None for genus 0.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, a closed, manifold, connected, oriented surface

    Returns
    -------
    (length, vertices) or None
        The cycle's length (in ``V``'s units) and its vertices in order.
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)
    E, he_edge, _ = edges(F)
    if len(V) - len(E) + len(F) >= 2:
        return None
    lengths = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    used = np.unique(F)
    picks = used[fixed_sample(len(used), min(roots, len(used)))]
    best = None
    for r in picks:
        for length, cycle in _tree_cotree_loops(V, F, E, he_edge, lengths, int(r)):
            if best is None or length < best[0]:
                best = (length, cycle)
    return best


def _cut_along(F: np.ndarray, n: int, cycle: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Cut the surface along a closed edge cycle: one side's corners get copies of the cycle's vertices."""
    c = np.asarray(cycle, np.int64)
    a, b = c, np.roll(c, -1)
    E, he_edge, count = edges(F)
    pairs = half_edge_pairs(F, (E, he_edge, count))
    two = pairs[0]
    n_e = int(F.max()) + 1
    key = E[two, 0] * np.int64(n_e) + E[two, 1]
    cut = np.isin(key, np.minimum(a, b) * np.int64(n_e) + np.maximum(a, b))
    kept = tuple(x[~cut] for x in pairs)
    return split_fans(F, n, kept)


def remove_handles(
    V: np.ndarray, F: np.ndarray, max_size: float = HANDLE_SIZE, roots: int = HANDLE_ROOTS
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[Handle]]:
    """Cut tiny handles, shortest first, and cap both sides of each cut: genus down by one per handle.

    A handle counts as tiny when the shortest loop around it found (:func:`shortest_handle_loop`)
    is at most ``max_size`` times the bounding box's diagonal: scanning and remeshing leave such
    bridges; a real handle (a mug's) is longer and stays, and the map then says the genus.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array, a closed, manifold, connected, oriented surface
    max_size : float
    roots : int

    Returns
    -------
    V2 : (n + h, 3) float array
        ``V``, then the cut's copies, then the caps' centres.
    F2 : (m + f, 3) int array
        ``F`` (its faces on one side of each cut on the copies), then the caps.
    extra : (h,) int array
        The vertex each added vertex copies, -1 for a cap's centre.
    handles : list of Handle

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.torus(r=0.05, n_minor=6)  # a thin ring: a handle 0.3 around in a 2.1-wide box
    >>> V2, F2, extra, handles = remove_handles(V, F, max_size=0.2)
    >>> len(handles), len(V2) - len(V) == len(extra)
    (1, True)
    >>> from conformap import validate
    >>> validate(V2, F2).valid
    True
    """
    return _cut_tiny_handles(V, F, max_size, roots)[:4]


def _cut_tiny_handles(V, F, max_size, roots):
    """:func:`remove_handles`, and the shortest handle loop left (a share of the diagonal; None: genus 0)."""
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    n0 = len(V)
    extra = np.zeros(0, np.int64)
    handles: list[Handle] = []
    while True:
        found = shortest_handle_loop(V, F, roots)
        if found is None or found[0] > max_size * diag:
            return V, F, extra, handles, None if found is None else found[0] / diag
        length, cycle = found
        n = len(V)
        F, originals = _cut_along(F, n, cycle)
        V = np.concatenate([V, V[originals]])
        V, F, holes = fill_holes(V, F)
        lookup = np.concatenate([np.arange(n0), extra])  # (a copy of an added vertex copies what it copies)
        extra = np.concatenate([extra, lookup[originals], np.full(len(holes), -1)])
        handles.append(Handle(length / diag, len(cycle), int(cycle[0])))


def boundary_loop_count(F: np.ndarray) -> int:
    """How many loops the boundary edges form (components of the boundary graph; any mesh).

    Examples
    --------
    >>> from conformap import gallery
    >>> boundary_loop_count(gallery.holed_sphere(2, holes=3)[1]), boundary_loop_count(gallery.icosphere(1)[1])
    (3, 0)
    """
    F = np.asarray(F)
    if len(F) and F.min() >= 0 and _reverses_paired(F, int(F.max()) + 1):
        return 0  # (closed: the sort of every edge below took 1.4-2.1 s of a 1.28M-vertex mesh's map)
    return len(boundary_loop_sizes(F))


#: Where every directed edge has its reverse, each vertex's out-neighbours' weights sum to its
#: in-neighbours' up to rounding (a few ulps of sums of about six); an edge without its reverse
#: leaves a difference of two random weights at its ends, this far apart but with chance about 1e-11.
_PAIRED_RTOL = 1e-12


def _reverses_paired(F: np.ndarray, n: int) -> bool:
    """Whether each directed edge ``(i, j)`` of ``F`` comes with ``(j, i)`` as often (a closed surface
    oriented consistently has no boundary then), in O(m) with no sort of the edges.

    Each vertex's out-neighbours are then its in-neighbours, the same multiset: their sums of fixed
    pseudo-random weights are compared (bincount). A mesh that is so always passes; one that is not
    fails but for a coincidence of weights (see :data:`_PAIRED_RTOL`), and the caller then counts
    exactly. The 1.28M-vertex subdivided bumpy_cube: 0.1 s, where the exact count took 1.4-2.1 s.
    """
    w = np.random.default_rng(20261221).uniform(1.0, 2.0, n)
    out, into = np.zeros(n), np.zeros(n)
    for k in range(3):
        i, j = F[:, k], F[:, (k + 1) % 3]
        out += np.bincount(i, w[j], n)
        into += np.bincount(j, w[i], n)
    return bool(np.all(np.abs(out - into) <= _PAIRED_RTOL * (out + into)))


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
    V: Any,
    F: Any,
    *,
    component: Any = None,
    fill: bool = False,
    max_hole_edges: int | None = None,
    keep_loops: int = 0,
    handles: float | None = None,
) -> list[Piece]:
    """The pieces of a mesh to map, after the options that make a map possible.

    With neither ``component`` nor ``fill`` the whole mesh is one piece, untouched (its checks
    then say what is wrong). Otherwise vertices that no face uses are left out, ``component``
    picks the connected pieces (``"largest"``, ``"all"`` or a number, 0 the largest by faces)
    and ``fill`` closes each piece's holes (:func:`fill_holes`); ``handles`` then cuts each closed
    piece's tiny handles (:func:`remove_handles`).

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
    handles : float, optional
        Cut handles whose loop is at most this share of the bounding box's diagonal (closed pieces).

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
    if component is None and not fill and handles is None:
        V, F = np.asarray(V), np.asarray(F)
        return [Piece(V, F, np.arange(len(V)), len(F))]  # (untouched: the map's checks say what is wrong)
    V, F = check_arrays(V, F)
    n = len(V)
    flab, sizes = face_components(F, n)
    chosen = _parse_component(component, len(sizes))
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    common = []
    if not used.all():
        common.append(
            f"left out {int((~used).sum())} vertices that belong to no face (first: "
            f"{', '.join(map(str, np.flatnonzero(~used)[:5]))})"
        )
    if component is not None and len(chosen) < len(sizes):
        left = [k for k in range(len(sizes)) if k not in chosen]
        common.append(
            f"left out {len(left)} of {len(sizes)} components ({int(sizes[left].sum())} faces; "
            f"faces per component, largest first: {sizes.tolist()[:8]})"
        )
    out = []
    for k in chosen:
        faces = np.flatnonzero(flab == k)
        verts, Fp = np.unique(F[faces], return_inverse=True)  # (sorted: the input's order kept)
        Fp = Fp.reshape(-1, 3)
        Vp, Fp2, holes = fill_holes(V[verts], Fp, max_hole_edges, keep_loops) if fill else (V[verts], Fp, [])
        notes = list(common)
        if holes:
            sizes_ = [h.edges for h in holes][:8]
            notes.append(
                f"closed {len(holes)} holes ({sum(h.edges for h in holes)} boundary edges; edges per hole: "
                f"{sizes_}) with {len(holes)} added vertices, left out of the output"
            )
        extra, cut, left = np.full(len(holes), -1, np.int64), [], ""
        if handles is not None:
            Vp, Fp2, extra, cut, said, left = cut_handles(Vp, Fp2, extra, handles)
            notes += [line.replace("vertices added)", "vertices added, left out of the output)") for line in said]
        label = f"component {k} of {len(sizes)}" if component is not None else ""
        number = k if component is not None else None
        out.append(
            Piece(Vp, Fp2, verts, len(Fp), label, number, holes, notes, handles=cut, extra=extra, handles_left=left)
        )
    return out


def cut_handles(V, F, extra, max_size):
    """:func:`remove_handles` on a piece when it is a closed surface, and what to say about it.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    extra : (k,) int array
        The piece's added vertices so far (each's input vertex, -1 for none); the cut's are appended.
    max_size : float
        The longest handle cut, a share of the bounding box's diagonal.

    Returns
    -------
    V2, F2 : the surface with its tiny handles cut and capped
    extra : (k2,) int array
    cut : list of the handles cut
    said : list of str, the report's lines
    left : str
        Why handles were left ("" when none is), with the size that would cut the shortest.
    """
    from conformap.mesh.checks import validate

    problems = validate(V, F).problems
    if problems and problems[0].error is not GenusError:
        return V, F, extra, [], [f"handles not looked for: {problems[0].message}"], ""
    if not problems:
        return V, F, extra, [], [], ""
    V2, F2, more, cut, left = _cut_tiny_handles(V, F, max_size, HANDLE_ROOTS)
    said = []
    if cut:
        said.append(
            f"cut {len(cut)} tiny handles (loops of {', '.join(f'{h.length:.3g}' for h in cut)} of the "
            f"bounding box's diagonal; {len(more)} vertices added)"
        )
    why = ""
    if left is not None:
        why = (
            f"genus {validate(V2, F2).genus} is left: the shortest loop around a handle is {left:.3g} of the "
            f"bounding box's diagonal, so --remove-handles {_ceil(left):g} would cut it (if a handle that "
            "long is an artefact and not part of the shape)"
        )
    return V2, F2, np.concatenate([extra, more]), cut, said, why


def _ceil(x: float) -> float:
    """``x`` rounded up to two significant digits (an option value that covers it)."""
    scale = 10.0 ** (np.floor(np.log10(x)) - 1)
    return float(np.ceil(x / scale * (1 - 1e-12)) * scale)
