"""Mesh checks: everything a sphere map needs to know before it solves.

:func:`validate` runs the checks of :data:`CHECKS` in order on a mesh and returns a
:class:`MeshReport` listing every problem found, with counts and the first offending
indices; :func:`check_mesh` raises the first of them as its own
:class:`~conformap.MeshError` subclass. Both leave the input arrays untouched and never
reorder or merge vertices. Each check is a small function of a :class:`_Mesh`, which
computes the edges and half-edge pairs that several checks share once."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from conformap._exceptions import (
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
from conformap.mesh.geometry import signed_volume, unit_scale, zero_area_faces
from conformap.mesh.problems import N_FIRST, MeshReport, Problem, _first, _first_edges, _fmt, _fmt_edges
from conformap.mesh.topology import (
    boundary_loop_sizes,
    corner_fans,
    edges,
    first_same_face,
    half_edge_pairs,
    vertex_components,
)

#: What :func:`validate` can check a mesh for: a closed surface, or one with a single boundary loop.
TARGETS = ("sphere", "disk")


def _all_real(V: np.ndarray) -> bool:
    """Whether an object array holds only real numbers (no bool, complex or text)."""
    real = (int, float, np.integer, np.floating)
    return all(isinstance(x, real) and not isinstance(x, (bool, np.bool_)) for x in V.ravel())


def as_mesh_arrays(V: Any, F: Any) -> tuple[np.ndarray, np.ndarray]:
    """Convert to ``float64 (n,3)`` and ``int64 (m,3)`` or raise NotTriangleMeshError."""
    try:
        raw = np.asarray(V)
    except (TypeError, ValueError) as exc:
        raise NotTriangleMeshError(f"vertices are not numeric: {exc}") from None
    if raw.dtype.kind not in "iuf" and not (raw.dtype.kind == "O" and _all_real(raw)):
        # (numpy would take booleans as 0/1 and drop imaginary parts with only a warning)
        raise NotTriangleMeshError(f"vertices should be real numbers, dtype is {raw.dtype}")
    Va = raw.astype(np.float64)
    if Va.ndim != 2 or Va.shape[1] != 3 or Va.shape[0] == 0:
        raise NotTriangleMeshError(f"vertices should have shape (n, 3) with n > 0, shape is {Va.shape}")
    try:
        Fraw = np.asarray(F)
    except (TypeError, ValueError) as exc:  # ragged lists, e.g. mixed polygons
        raise NotTriangleMeshError(f"faces are not a rectangular array: {exc}") from None
    if Fraw.ndim != 2 or Fraw.shape[1] != 3 or Fraw.shape[0] == 0:
        raise NotTriangleMeshError(f"faces should have shape (m, 3) with m > 0 (triangles), shape is {Fraw.shape}")
    if Fraw.dtype.kind == "b":
        raise NotTriangleMeshError("faces should hold integer vertex indices, dtype is bool")
    if Fraw.dtype.kind in "iu":
        Fa = Fraw.astype(np.int64)
    elif Fraw.dtype.kind == "f" and np.all(np.isfinite(Fraw)) and np.all(Fraw == np.round(Fraw)):
        Fa = Fraw.astype(np.int64)
    else:
        raise NotTriangleMeshError(f"faces should hold integer vertex indices, dtype is {Fraw.dtype}")
    return Va, Fa


class _Mesh:
    """The arrays under check and what several checks share, each computed once when first needed."""

    def __init__(self, V: np.ndarray, F: np.ndarray, report: MeshReport, target: str = "sphere"):
        self.V, self.F, self.report, self.target = V, F, report, target
        self.n, self.m = len(V), len(F)
        self.finite = True  # set by the coordinates check
        self.repeated = np.zeros(0, np.int64)  # faces repeating an index, set by the index check
        self.stop = False  # set by a check after which nothing is meaningful

    @cached_property
    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return edges(self.F)

    @cached_property
    def pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The two half-edges ``h1, h2`` of every interior edge ``two``, and whether they run the same way."""
        return half_edge_pairs(self.F, self.edges)

    @cached_property
    def used(self) -> np.ndarray:
        used = np.zeros(self.n, bool)
        used[self.F.ravel()] = True
        return used

    @cached_property
    def components(self) -> np.ndarray:
        """The component label of every vertex (through the edges)."""
        return vertex_components(self.edges[0], self.n)


def _problem(
    error: type[MeshError],
    what: str,
    idx: Any,
    *,
    edges_: bool = False,
    label: str = "first",
    inner: str = "",
    tail: str = "",
) -> Problem:
    """A problem naming its count and first offenders: ``"<count> <what> (<label>: ...<inner>)<tail>"``."""
    first = _first_edges(idx) if edges_ else _first(idx)
    shown = _fmt_edges(first) if edges_ else _fmt(first)
    return Problem(error, f"{len(idx)} {what} ({label}: {shown}{inner}){tail}", len(idx), first)


#: No offending rows.
_NONE = np.zeros(0, dtype=np.intp)


_NONE.flags.writeable = False


def _check_coordinates(mesh: _Mesh) -> list[Problem]:
    # (a finite sum has no NaN or infinity in it: the rows are sought only where it is not, since
    # numpy's reduction along the short axis costs far more than the sum)
    V = mesh.V
    with np.errstate(over="ignore", invalid="ignore"):  # (huge coordinates may sum to infinity)
        total = V.sum()
    bad = _NONE if np.isfinite(total) else np.flatnonzero(~np.isfinite(V).all(axis=1))
    mesh.finite = not bad.size
    tail = "; conformap repair (or map --repair) drops the faces on them"
    return (
        [_problem(NonFiniteCoordinatesError, "vertices have NaN or infinite coordinates", bad, tail=tail)]
        if bad.size
        else []
    )


def _check_indices(mesh: _Mesh) -> list[Problem]:
    F, n = mesh.F, mesh.n
    inside = F.size == 0 or (F.min() >= 0 and F.max() < n)  # (as the sum above: no row scan where all is well)
    out = _NONE if inside else np.flatnonzero(((F < 0) | (F >= n)).any(axis=1))
    rep = np.flatnonzero((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0]))
    mesh.repeated, mesh.stop = rep, bool(out.size)  # nothing below is meaningful with indices out of range
    return [
        _problem(
            FaceIndexError,
            f"faces {what}",
            idx,
            label="first faces",
            inner=f"; face {idx[0]} is {F[idx[0]].tolist()}",
            tail=tail,
        )
        for idx, what, tail in (
            (out, f"use vertex indices outside 0..{n - 1} (0-based: an OBJ file's 1 is 0 here)", ""),
            (rep, "repeat a vertex index", "; conformap repair (or map --repair) drops them"),
        )
        if idx.size
    ]


def _check_degenerate(mesh: _Mesh) -> list[Problem]:
    if not mesh.finite:
        return []
    degen = np.flatnonzero(zero_area_faces(mesh.V, mesh.F))
    degen = np.setdiff1d(degen, mesh.repeated)  # repeated indices already reported
    if not degen.size:
        return []
    return [
        _problem(
            DegenerateFaceError, "faces have zero area", degen, tail="; conformap repair (or map --repair) drops them"
        )
    ]


def _check_duplicates(mesh: _Mesh) -> list[Problem]:
    first_of = first_same_face(mesh.F)  # earliest face with the same vertices
    dup = np.flatnonzero(first_of != np.arange(mesh.m))
    if not dup.size:
        return []
    inner = f"; face {dup[0]} duplicates face {first_of[dup[0]]}"
    tail = "; conformap repair (or map --repair) drops them"
    return [_problem(DuplicateFaceError, "faces repeat the vertices of an earlier face", dup, inner=inner, tail=tail)]


def _check_edges(mesh: _Mesh) -> list[Problem]:
    E, _, count = mesh.edges
    mesh.report.n_edges = len(E)
    nm = np.flatnonzero(count > 2)
    return (
        [
            _problem(
                NonManifoldEdgeError,
                "edges are shared by more than two faces",
                E[nm],
                edges_=True,
                tail="; conformap repair (or map --repair) keeps the first two faces of each",
            )
        ]
        if nm.size
        else []
    )


#: Loop sizes listed in a message before "...".
MAX_LISTED = 8


def _check_boundary(mesh: _Mesh) -> list[Problem]:
    E, _, count = mesh.edges
    Eb = E[count == 1]
    rep = mesh.report
    rep.n_boundary_edges, rep.n_boundary_loops = len(Eb), 0
    if not len(Eb):
        return []
    sizes = boundary_loop_sizes(mesh.F, mesh.n, mesh.edges)  # (edges per loop, largest first)
    rep.n_boundary_loops = len(sizes)
    rep.boundary_loop_edges = sizes.tolist()
    if mesh.target == "disk" and rep.n_boundary_loops == 1:
        return []
    shown = ", ".join(map(str, sizes[:MAX_LISTED])) + (", ..." if len(sizes) > MAX_LISTED else "")
    first = _first_edges(Eb)
    found = (
        f"mesh has {len(Eb)} boundary edges in {rep.n_boundary_loops} loop(s) (edges per loop, largest first: "
        f"[{shown}]; first edges: {_fmt_edges(first)})"
    )
    if mesh.target == "disk":
        way = (
            "a disk map needs exactly one boundary loop: --fill-holes closes all loops but the largest "
            "(in Python: conformap.mesh.prepare.pieces(V, F, fill=True, keep_loops=1))"
        )
    else:
        way = "a sphere map needs a closed surface: --fill-holes closes the holes (conformap.mesh.prepare.pieces)" + (
            ", or map the surface to the disk, as `conformap map` does by default for one loop (--target disk)"
            if rep.n_boundary_loops == 1
            else ", or close all but the largest and map to the disk (--target disk --fill-holes)"
        )
    return [Problem(NotClosedError, f"{found}; {way}", len(Eb), first)]


def _check_orientation(mesh: _Mesh) -> list[Problem]:
    two, _, _, same_dir = mesh.pairs
    bad = mesh.edges[0][two[same_dir]]
    if not len(bad):
        return []
    what = "edges are used twice in the same direction"
    tail = (
        ": faces are oriented inconsistently or the surface is non-orientable; "
        "conformap repair (or map --repair) orients each piece consistently"
    )
    return [_problem(OrientationError, what, bad, edges_=True, tail=tail)]


def _fans(mesh: _Mesh) -> np.ndarray:
    """Number of corner fans around each vertex: the corners of a vertex linked across shared edges."""
    labels = corner_fans(mesh.F, mesh.pairs)
    owner = np.empty(int(labels.max()) + 1 if labels.size else 0, dtype=np.int64)
    owner[labels] = mesh.F.ravel()  # (a fan's corners are all one vertex's: no unique of pairs needed)
    return np.bincount(owner, minlength=mesh.n)


def _check_vertices(mesh: _Mesh) -> list[Problem]:
    nfans = _fans(mesh)
    pinched = np.flatnonzero(nfans > 1)
    if not pinched.size:
        return []
    what = "vertices are pinched: their faces form more than one fan"
    inner = f"; vertex {pinched[0]} has {nfans[pinched[0]]} fans"
    tail = "; conformap repair (or map --repair) gives each fan its own copy of the vertex"
    return [_problem(NonManifoldVertexError, what, pinched, inner=inner, tail=tail)]


def _check_unreferenced(mesh: _Mesh) -> list[Problem]:
    unref = np.flatnonzero(~mesh.used)
    if not unref.size:
        return []
    tail = (
        "; remove them (conformap keeps your vertex order, so it will not drop them silently): "
        "`conformap repair`, or --component largest, which maps the largest piece and writes the index map"
    )
    return [_problem(UnreferencedVertexError, "vertices belong to no face", unref, tail=tail)]


def _check_components(mesh: _Mesh) -> list[Problem]:
    vlab = mesh.components
    comp = np.unique(vlab[mesh.used])
    mesh.report.n_components = int(comp.size)
    if comp.size < 2:
        return []
    sizes = np.bincount(vlab[mesh.F[:, 0]], minlength=vlab.max() + 1)[comp]
    msg = (
        f"mesh has {comp.size} connected components (faces per component, largest first: "
        f"{sorted(sizes.tolist(), reverse=True)[:N_FIRST]}); map the largest with --component largest, "
        "each one separately with --component all, or one by number with --component N (conformap.mesh.prepare.pieces)"
    )
    return [Problem(DisconnectedError, msg, int(comp.size), [])]


def _check_genus(mesh: _Mesh) -> list[Problem]:
    rep = mesh.report
    chi = int(mesh.used.sum()) - rep.n_edges + mesh.m
    rep.euler_characteristic = chi
    topology_defined = not any(
        p.error in (NonManifoldEdgeError, NonManifoldVertexError, OrientationError, NotClosedError, DisconnectedError)
        for p in rep.problems
    )
    if not topology_defined:
        return []
    loops = rep.n_boundary_loops or 0
    rep.genus = (2 - loops - chi) // 2
    if not loops:
        rep.signed_volume = signed_volume(mesh.V, mesh.F)
    if rep.genus == 0:
        return []
    target = "the disk" if loops else "the sphere"
    msg = (
        f"surface has genus {rep.genus} (Euler characteristic {chi}, expected {2 - loops}): it has handles, and a "
        f"map to {target} needs genus 0: cut the surface along each handle first, or, if the handles are tiny "
        "(scanning or remeshing artefacts), cut and cap them with --remove-handles [SIZE] on map or repair "
        "(conformap.mesh.prepare.remove_handles)"
    )
    return [Problem(GenusError, msg, rep.genus, [])]


@dataclass(frozen=True)
class Check:
    """One check of :func:`validate`: the error it names and the function finding it."""

    error: type[MeshError]
    run: Callable[[_Mesh], list[Problem]]


#: The checks of :func:`validate`, in the order they run (and the README lists them).
CHECKS: tuple[Check, ...] = (
    Check(NonFiniteCoordinatesError, _check_coordinates),
    Check(FaceIndexError, _check_indices),
    Check(DegenerateFaceError, _check_degenerate),
    Check(DuplicateFaceError, _check_duplicates),
    Check(NonManifoldEdgeError, _check_edges),
    Check(NotClosedError, _check_boundary),
    Check(OrientationError, _check_orientation),
    Check(NonManifoldVertexError, _check_vertices),
    Check(UnreferencedVertexError, _check_unreferenced),
    Check(DisconnectedError, _check_components),
    Check(GenusError, _check_genus),
)


#: Every error :func:`validate` can report, in order: the array shapes first, then :data:`CHECKS`.
CHECK_ORDER: tuple[type[MeshError], ...] = (NotTriangleMeshError, *(c.error for c in CHECKS))


def validate(V: Any, F: Any, target: str = "sphere") -> MeshReport:
    """Check that a triangle mesh is a closed (or disk-like), manifold, connected genus-0 surface.

    Every problem found is listed (not just the first) with counts and the first
    offending indices, in the order of :data:`CHECK_ORDER`. Checks that an earlier
    problem makes meaningless (for example topology when faces index out of range) are skipped.

    Parameters
    ----------
    V : (n, 3) float array
        Vertex positions.
    F : (m, 3) int array
        Triangles, indices into ``V``.
    target : {"sphere", "disk"}
        ``"disk"``: one boundary loop is expected instead of none (:func:`conformap.disk_map`).

    Returns
    -------
    report : MeshReport
        ``report.valid`` is True for a mesh :func:`conformap.sphere_map` (or, for ``"disk"``,
        :func:`conformap.disk_map`) accepts.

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
    try:
        V, F = as_mesh_arrays(V, F)
    except NotTriangleMeshError as exc:
        rep.problems.append(Problem(NotTriangleMeshError, str(exc), 1))
        return rep
    rep.n_vertices, rep.n_faces = len(V), len(F)
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, not {target!r}")
    mesh = _Mesh(unit_scale(V), F, rep, target)  # (a valid mesh at 1e160 or 1e-100 is not degenerate)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # NaN or inf input: reported, not warned
        for check in CHECKS:
            rep.problems.extend(check.run(mesh))
            if mesh.stop:
                break
    return rep


def check_arrays(V: Any, F: Any) -> tuple[np.ndarray, np.ndarray]:
    """The arrays as ``float64`` / ``int64`` after the checks nothing else can do without: shapes, indices in range.

    For the steps that work on a mesh before it is fully valid (repair, closing holes, picking
    pieces): they need no more, and every later problem is theirs to handle or the map's to report.

    Raises
    ------
    NotTriangleMeshError, FaceIndexError
        As :func:`validate` names them.
    """
    Va, Fa = as_mesh_arrays(V, F)
    mesh = _Mesh(Va, Fa, MeshReport())
    out = [p for p in _check_indices(mesh) if mesh.stop]
    if out:
        raise FaceIndexError(out[0].message)
    return Va, Fa


def check_mesh(V: Any, F: Any, target: str = "sphere") -> tuple[np.ndarray, np.ndarray, MeshReport]:
    """Validate a mesh and return it as ``float64`` / ``int64`` arrays, or raise.

    Parameters
    ----------
    V : (n, 3) array_like
    F : (m, 3) array_like of int
    target : {"sphere", "disk"}
        See :func:`validate`.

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
    rep = validate(V, F, target)
    rep.raise_first()
    Va, Fa = as_mesh_arrays(V, F)
    return np.array(Va, dtype=np.float64, order="C"), np.array(Fa, order="C"), rep
