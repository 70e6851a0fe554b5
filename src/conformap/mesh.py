"""Mesh checks and topology: everything a sphere map needs to know before it solves.

:func:`validate` inspects a mesh and returns a :class:`MeshReport` listing every
problem it finds, with counts and the first offending indices; :func:`check_mesh`
raises the first of them as its own :class:`~conformap.MeshError` subclass. Both
leave the input arrays untouched and never reorder or merge vertices.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from . import _tol
from ._exceptions import (
    DegenerateFaceError,
    DisconnectedError,
    DuplicateFaceError,
    FaceIndexError,
    GenusError,
    MeshError,
    NonFiniteCoordinatesError,
    NonManifoldEdgeError,
    NonManifoldVertexError,
    NotClosedError,
    NotTriangleMeshError,
    OrientationError,
    UnreferencedVertexError,
)
from ._numeric import cross_rows, dot_rows

__all__ = [
    "MeshReport",
    "Problem",
    "validate",
    "check_mesh",
    "edges",
    "edge_vectors",
    "corner_products",
    "face_areas",
    "shape_quality",
    "vertex_areas",
    "signed_volume",
    "edge_path_distances",
]

#: How many offending indices a message names.
N_FIRST = 5


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a mesh.

    Attributes
    ----------
    error : type
        The :class:`~conformap.MeshError` subclass that names it.
    message : str
        One line: what, how many, the first offenders, what to do.
    count : int
        How many faces, edges or vertices are affected.
    first : list
        The first offending indices (faces, vertices or ``(i, j)`` edges).
    """

    error: type[MeshError]
    message: str
    count: int
    first: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "error": self.error.__name__,
            "message": self.message,
            "count": int(self.count),
            "first": [list(map(int, x)) if isinstance(x, tuple) else int(x) for x in self.first],
        }


@dataclass
class MeshReport:
    """Validity and topology of a triangle mesh, as found by :func:`validate`.

    Counts that could not be computed (because an earlier problem made them
    meaningless) are ``None``.
    """

    n_vertices: int | None = None
    n_faces: int | None = None
    n_edges: int | None = None
    n_boundary_edges: int | None = None
    n_boundary_loops: int | None = None
    n_components: int | None = None
    euler_characteristic: int | None = None
    genus: int | None = None
    signed_volume: float | None = None
    problems: list[Problem] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        """True when a sphere map can be computed."""
        return not self.problems

    @property
    def inward(self) -> bool | None:
        """True when the faces are consistently oriented with normals pointing in."""
        if self.signed_volume is None:
            return None
        return self.signed_volume < 0

    def raise_first(self) -> None:
        """Raise the first problem as its own exception type; do nothing when valid."""
        if self.problems:
            p = self.problems[0]
            more = len(self.problems) - 1
            tail = f" (and {more} more problem{'s' if more > 1 else ''}; run `conformap check`)" if more else ""
            raise p.error(p.message + tail)

    def to_dict(self) -> dict[str, Any]:
        return {
            "valid": self.valid,
            "vertices": self.n_vertices,
            "faces": self.n_faces,
            "edges": self.n_edges,
            "boundary_edges": self.n_boundary_edges,
            "boundary_loops": self.n_boundary_loops,
            "components": self.n_components,
            "euler_characteristic": self.euler_characteristic,
            "genus": self.genus,
            "signed_volume": self.signed_volume,
            "orientation": None if self.inward is None else ("inward" if self.inward else "outward"),
            "problems": [p.to_dict() for p in self.problems],
        }

    def format(self) -> str:
        """A short human-readable report, one fact per line."""

        def show(x: object) -> str:
            return "-" if x is None else str(x)

        lines = [
            f"vertices:        {show(self.n_vertices)}",
            f"faces:           {show(self.n_faces)}",
            f"edges:           {show(self.n_edges)}",
            f"boundary edges:  {show(self.n_boundary_edges)} in {show(self.n_boundary_loops)} loop(s)",
            f"components:      {show(self.n_components)}",
            f"euler char.:     {show(self.euler_characteristic)}",
            f"genus:           {show(self.genus)}",
        ]
        if self.inward is not None:
            lines.append(
                "orientation:     "
                + (
                    "inward (faces will be flipped for the map; your file is kept as it is)"
                    if self.inward
                    else "outward"
                )
            )
        if self.valid:
            lines.append("valid:           yes, a closed genus-0 surface")
        else:
            lines.append(f"valid:           no, {len(self.problems)} problem(s)")
            lines += [f"  {p.error.__name__}: {p.message}" for p in self.problems]
        return "\n".join(lines)


def _first(idx: np.ndarray) -> list:
    return [int(i) for i in np.asarray(idx).ravel()[:N_FIRST]]


def _first_edges(e: np.ndarray) -> list:
    return [(int(a), int(b)) for a, b in np.asarray(e)[:N_FIRST]]


def _fmt(idx: list) -> str:
    return ", ".join(str(i) for i in idx)


def _fmt_edges(e: list) -> str:
    return ", ".join(f"{a}-{b}" for a, b in e)


def _as_arrays(V: Any, F: Any) -> tuple[np.ndarray, np.ndarray]:
    """Convert to ``float64 (n,3)`` and ``int64 (m,3)`` or raise NotTriangleMeshError."""
    try:
        Va = np.asarray(V, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise NotTriangleMeshError(f"vertices are not numeric: {exc}") from None
    if Va.ndim != 2 or Va.shape[1] != 3 or Va.shape[0] == 0:
        raise NotTriangleMeshError(f"vertices should have shape (n, 3) with n > 0, shape is {Va.shape}")
    try:
        Fraw = np.asarray(F)
    except (TypeError, ValueError) as exc:  # ragged lists, e.g. mixed polygons
        raise NotTriangleMeshError(f"faces are not a rectangular array: {exc}") from None
    if Fraw.ndim != 2 or Fraw.shape[1] != 3 or Fraw.shape[0] == 0:
        raise NotTriangleMeshError(f"faces should have shape (m, 3) with m > 0 (triangles), shape is {Fraw.shape}")
    if Fraw.dtype.kind in "iu":
        Fa = Fraw.astype(np.int64)
    elif Fraw.dtype.kind == "f" and np.all(np.isfinite(Fraw)) and np.all(Fraw == np.round(Fraw)):
        Fa = Fraw.astype(np.int64)
    else:
        raise NotTriangleMeshError(f"faces should hold integer vertex indices, dtype is {Fraw.dtype}")
    return Va, Fa


def edges(F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique undirected edges of a triangle mesh.

    Parameters
    ----------
    F : (m, 3) int array

    Returns
    -------
    E : (k, 2) int array
        Unique edges, ``E[:, 0] < E[:, 1]``.
    he_edge : (3m,) int array
        For half-edge ``3*f + c`` (from ``F[f, c]`` to ``F[f, (c+1) % 3]``) its row in ``E``.
    count : (k,) int array
        Number of faces using each edge.

    Examples
    --------
    >>> import numpy as np
    >>> E, he, count = edges(np.array([[0, 1, 2], [0, 2, 3]]))
    >>> E.tolist(), count.tolist()
    ([[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]], [1, 2, 1, 1, 1])
    """
    F = np.asarray(F, dtype=np.int64)
    src = F.ravel()
    dst = np.roll(F, -1, axis=1).ravel()
    lo, hi = np.minimum(src, dst), np.maximum(src, dst)
    n = int(F.max()) + 1 if F.size else 0
    E_keys, he_edge, count = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
    E = np.stack([E_keys // n, E_keys % n], axis=1) if n else np.zeros((0, 2), np.int64)
    return E, he_edge.ravel(), count


def edge_vectors(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The edge opposite each corner, oriented along the face.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    Ev : (m, 3, 3) float array
        ``Ev[f, k] = V[F[f, k+2]] - V[F[f, k+1]]`` (indices mod 3).
    """
    P = np.asarray(V, dtype=float)[np.asarray(F)]  # (m, 3, 3): corner positions
    return np.roll(P, -2, axis=1) - np.roll(P, -1, axis=1)


def _double_areas(e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """Twice the triangle areas from two of each face's edges, (m, 3) each (e.g. ``Ev[:, 0], Ev[:, 1]``)."""
    c = cross_rows(e0, e1)
    return np.sqrt(dot_rows(c, c))


def corner_products(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dot and cross-product norm of the two edges leaving each corner.

    With ``u, w`` the edges from corner ``k`` to the next and the previous corner,
    the angle there is ``atan2(|u x w|, u . w)`` and its cotangent ``u . w / |u x w|``.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    dot, cross : (m, 3) float arrays
    """
    Ev = edge_vectors(V, F)
    u = -np.roll(Ev, -2, axis=1)  # corner k -> k+1 is minus the edge opposite k+2
    w = np.roll(Ev, -1, axis=1)  # corner k -> k+2 is the edge opposite k+1
    return np.einsum("ijk,ijk->ij", u, w), np.linalg.norm(np.cross(u, w), axis=2)


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Areas of the triangles.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    A : (m,) float array
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F)
    # Only two edges are needed: gathering them directly halves the cost (a hot loop in mobius).
    p1, p2 = V[F[:, 1]], V[F[:, 2]]
    return 0.5 * _double_areas(p2 - p1, V[F[:, 0]] - p2)


def shape_quality(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Triangle shape quality ``4 sqrt(3) A / (l1^2 + l2^2 + l3^2)``: 1 equilateral, 0 degenerate.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    q : (m,) float array in [0, 1]
    """
    Ev = edge_vectors(V, F)
    return 2.0 * np.sqrt(3.0) * _double_areas(Ev[:, 0], Ev[:, 1]) / (Ev**2).sum(axis=(1, 2))


def vertex_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas: a third of the area of each incident face.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    a : (n,) float array, summing to the surface area
    """
    A = face_areas(V, F)
    return np.bincount(np.asarray(F).ravel(), weights=np.repeat(A / 3.0, 3), minlength=len(V))


def edge_path_distances(V: np.ndarray, F: np.ndarray, source: int) -> np.ndarray:
    """Shortest-path distance along mesh edges from one vertex to every vertex.

    An upper bound on the geodesic distance that converges to it as the mesh is
    refined; enough to pick far-apart poles.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    source : int

    Returns
    -------
    d : (n,) float array (``inf`` for vertices not connected to ``source``)
    """
    from scipy.sparse.csgraph import dijkstra

    E, _, _ = edges(F)
    w = np.linalg.norm(np.asarray(V, dtype=float)[E[:, 0]] - np.asarray(V, dtype=float)[E[:, 1]], axis=1)
    n = len(V)
    g = sp.coo_matrix((w, (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(g, directed=False, indices=int(source))


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Signed volume enclosed by a closed, consistently oriented mesh (positive: outward normals).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    """
    V = np.asarray(V, dtype=float)
    F = np.asarray(F)
    c = V[np.unique(F)].mean(axis=0)  # about the centroid, to avoid cancellation far from 0
    a, b, d = V[F[:, 0]] - c, V[F[:, 1]] - c, V[F[:, 2]] - c
    return float(np.einsum("ij,ij->i", a, np.cross(b, d)).sum() / 6.0)


def validate(V: Any, F: Any) -> MeshReport:
    """Check that a triangle mesh is a closed, manifold, connected genus-0 surface.

    Every problem found is listed (not just the first) with counts and the first
    offending indices. Checks that an earlier problem makes meaningless (for
    example topology when faces index out of range) are skipped.

    Parameters
    ----------
    V : (n, 3) float array
        Vertex positions.
    F : (m, 3) int array
        Triangles, indices into ``V``.

    Returns
    -------
    report : MeshReport
        ``report.valid`` is True for a mesh :func:`conformap.sphere_map` accepts.

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.octahedron()
    >>> validate(V, F).valid
    True
    >>> V, F = gallery.torus()
    >>> r = validate(V, F)
    >>> r.genus, r.problems[0].error.__name__
    (1, 'GenusError')
    """
    rep = MeshReport()
    probs = rep.problems
    try:
        V, F = _as_arrays(V, F)
    except NotTriangleMeshError as exc:
        probs.append(Problem(NotTriangleMeshError, str(exc), 1))
        return rep
    n, m = len(V), len(F)
    rep.n_vertices, rep.n_faces = n, m

    bad_rows = np.flatnonzero(~np.all(np.isfinite(V), axis=1))
    if bad_rows.size:
        probs.append(
            Problem(
                NonFiniteCoordinatesError,
                f"{bad_rows.size} vertices have NaN or infinite coordinates (first: {_fmt(_first(bad_rows))})",
                bad_rows.size,
                _first(bad_rows),
            )
        )

    out = np.flatnonzero(np.any((F < 0) | (F >= n), axis=1))
    rep_idx = np.flatnonzero((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0]))
    if out.size:
        probs.append(
            Problem(
                FaceIndexError,
                f"{out.size} faces use vertex indices outside 0..{n - 1} (first faces: {_fmt(_first(out))}; "
                f"face {out[0]} is {F[out[0]].tolist()})",
                out.size,
                _first(out),
            )
        )
    if rep_idx.size:
        probs.append(
            Problem(
                FaceIndexError,
                f"{rep_idx.size} faces repeat a vertex index (first faces: {_fmt(_first(rep_idx))}; "
                f"face {rep_idx[0]} is {F[rep_idx[0]].tolist()})",
                rep_idx.size,
                _first(rep_idx),
            )
        )
    if out.size:
        return rep  # nothing below is meaningful with indices out of range

    if not bad_rows.size:
        Ev = edge_vectors(V, F)
        dbl = _double_areas(Ev[:, 0], Ev[:, 1])
        degen = np.flatnonzero(dbl <= _tol.DEGENERATE_AREA_EPS * (Ev**2).sum(axis=2).max(axis=1))
        degen = np.setdiff1d(degen, rep_idx)  # repeated indices already reported
        if degen.size:
            probs.append(
                Problem(
                    DegenerateFaceError,
                    f"{degen.size} faces have zero area (first: {_fmt(_first(degen))}); remove them or repair the mesh",
                    degen.size,
                    _first(degen),
                )
            )

    # Duplicate faces: sort each face's indices, then the faces (lexsort is far faster
    # than np.unique(axis=0)); a face equal to its predecessor in that order is a repeat.
    Fs = np.sort(F, axis=1)
    order = np.lexsort((np.arange(m), Fs[:, 2], Fs[:, 1], Fs[:, 0]))
    same = np.all(Fs[order[1:]] == Fs[order[:-1]], axis=1)
    group_start = np.maximum.accumulate(np.where(np.concatenate([[True], ~same]), np.arange(m), 0))
    first_of = np.empty(m, np.int64)
    first_of[order] = order[group_start]  # earliest face with the same vertices
    dup = np.flatnonzero(first_of != np.arange(m))
    if dup.size:
        probs.append(
            Problem(
                DuplicateFaceError,
                f"{dup.size} faces repeat the vertices of an earlier face (first: {_fmt(_first(dup))}; "
                f"face {dup[0]} duplicates face {first_of[dup[0]]})",
                dup.size,
                _first(dup),
            )
        )

    E, he_edge, ecount = edges(F)
    rep.n_edges = len(E)
    nm = np.flatnonzero(ecount > 2)
    if nm.size:
        probs.append(
            Problem(
                NonManifoldEdgeError,
                f"{nm.size} edges are shared by more than two faces (first: {_fmt_edges(_first_edges(E[nm]))})",
                nm.size,
                _first_edges(E[nm]),
            )
        )
    bd = np.flatnonzero(ecount == 1)
    rep.n_boundary_edges = int(bd.size)
    if bd.size:
        Eb = E[bd]
        g = sp.coo_matrix((np.ones(len(Eb)), (Eb[:, 0], Eb[:, 1])), shape=(n, n))
        _, lab = connected_components(g, directed=False)
        rep.n_boundary_loops = int(np.unique(lab[np.unique(Eb)]).size)
        probs.append(
            Problem(
                NotClosedError,
                f"mesh has {bd.size} boundary edges in {rep.n_boundary_loops} loop(s) "
                f"(first: {_fmt_edges(_first_edges(Eb))}); a sphere map needs a closed surface",
                bd.size,
                _first_edges(Eb),
            )
        )
    else:
        rep.n_boundary_loops = 0

    # Pair the two half-edges of every interior edge.
    he_src = F.ravel()
    order = np.argsort(he_edge, kind="stable")
    starts = np.concatenate([[0], np.cumsum(ecount)[:-1]])
    two = np.flatnonzero(ecount == 2)
    h1, h2 = order[starts[two]], order[starts[two] + 1]
    same_dir = he_src[h1] == he_src[h2]
    bad_or = two[same_dir]
    if bad_or.size:
        probs.append(
            Problem(
                OrientationError,
                f"{bad_or.size} edges are used twice in the same direction (first: "
                f"{_fmt_edges(_first_edges(E[bad_or]))}): faces are oriented inconsistently "
                "or the surface is non-orientable",
                bad_or.size,
                _first_edges(E[bad_or]),
            )
        )

    # Non-manifold vertices: link the corners of each vertex across shared edges;
    # a manifold vertex has all its corners in one fan.
    def nxt(h: np.ndarray) -> np.ndarray:
        return 3 * (h // 3) + (h % 3 + 1) % 3

    a1, b1 = h1, nxt(h1)  # corners of src and dst of half-edge h1
    a2, b2 = h2, nxt(h2)
    ra = np.where(same_dir, a2, b2)
    rb = np.where(same_dir, b2, a2)
    g = sp.coo_matrix(
        (np.ones(2 * len(two)), (np.concatenate([a1, b1]), np.concatenate([ra, rb]))), shape=(3 * m, 3 * m)
    )
    _, corner_lab = connected_components(g, directed=False)
    fans = np.unique(he_src * np.int64(3 * m) + corner_lab)  # distinct (vertex, fan) pairs
    nfans = np.bincount(fans // (3 * m), minlength=n)
    pinched = np.flatnonzero(nfans > 1)
    if pinched.size:
        probs.append(
            Problem(
                NonManifoldVertexError,
                f"{pinched.size} vertices are pinched: their faces form more than one fan "
                f"(first: {_fmt(_first(pinched))}; vertex {pinched[0]} has {nfans[pinched[0]]} fans)",
                pinched.size,
                _first(pinched),
            )
        )

    used = np.zeros(n, bool)
    used[F.ravel()] = True
    unref = np.flatnonzero(~used)
    if unref.size:
        probs.append(
            Problem(
                UnreferencedVertexError,
                f"{unref.size} vertices belong to no face (first: {_fmt(_first(unref))}); "
                "remove them (conformap keeps your vertex order, so it will not drop them silently)",
                unref.size,
                _first(unref),
            )
        )

    g = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    _, vlab = connected_components(g, directed=False)
    comp = np.unique(vlab[used])
    rep.n_components = int(comp.size)
    if comp.size > 1:
        sizes = np.bincount(vlab[F[:, 0]], minlength=vlab.max() + 1)[comp]
        probs.append(
            Problem(
                DisconnectedError,
                f"mesh has {comp.size} connected components (faces per component, largest first: "
                f"{sorted(sizes.tolist(), reverse=True)[:N_FIRST]}); map each one separately",
                int(comp.size),
                [],
            )
        )

    chi = int(used.sum()) - len(E) + m
    rep.euler_characteristic = chi
    manifold = not (nm.size or pinched.size or bad_or.size)
    if manifold and not bd.size and comp.size == 1:
        rep.genus = (2 - chi) // 2
        rep.signed_volume = signed_volume(V, F)
        if chi != 2:
            probs.append(
                Problem(
                    GenusError,
                    f"surface has genus {rep.genus} (Euler characteristic {chi}, expected 2): "
                    "it has handles and cannot be mapped to the sphere without cuts",
                    rep.genus,
                    [],
                )
            )
    return rep


def check_mesh(V: Any, F: Any) -> tuple[np.ndarray, np.ndarray, MeshReport]:
    """Validate a mesh and return it as ``float64`` / ``int64`` arrays, or raise.

    Parameters
    ----------
    V : (n, 3) array_like
    F : (m, 3) array_like of int

    Returns
    -------
    V : (n, 3) float64 array
        A copy; the input is never modified.
    F : (m, 3) int64 array
    report : MeshReport

    Raises
    ------
    MeshError
        The subclass that names the first problem :func:`validate` found.
    """
    rep = validate(V, F)
    rep.raise_first()
    Va, Fa = _as_arrays(V, F)
    return np.array(Va, dtype=np.float64, order="C"), np.array(Fa, order="C"), rep
