"""Reading and writing triangle meshes, through meshio (the ``io`` extra).

Vertices are returned in file order and never merged, so per-vertex data lines
up, except for STL, which stores each triangle's corners separately: there the
corners are merged by exact position (in order of first appearance) and the
returned :attr:`MeshFile.vertex_map` says which vertex each stored corner became.

Writing is atomic: the file is written under a temporary name in the target's
folder and renamed over the target only once complete, so a failed write never
leaves a partial file or clobbers an existing one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from conformap._exceptions import ConformapError, MeshReadError, MeshWriteError, NotTriangleMeshError
from conformap._numeric import as_float64
from conformap._optional import require
from conformap.io.files import MeshFile, atomic_write, unreadable, write_bytes

__all__ = [
    "FORMATS",
    "GLTF_SUFFIXES",
    "WRITE_FORMATS",
    "MeshFile",
    "read_mesh",
    "write_mesh",
    "format_of",
    "mesh_suffix",
    "output_format",
]

#: Registry: file suffix -> meshio format name. The CLI's help is built from it.
FORMATS: dict[str, str] = {".obj": "obj", ".ply": "ply", ".off": "off", ".stl": "stl"}
#: glTF's suffixes: read (through trimesh, the texture extra), written textured by ``conformap texture``.
GLTF_SUFFIXES = (".glb", ".gltf")
#: What :func:`read_mesh` reads, in words (the commands' help says it).
READABLE = "OBJ, PLY, OFF, STL, GIFTI (.gii, .gii.gz), a FreeSurfer surface (lh.white, ...) or glTF (.glb, .gltf)"
#: Every format ``write_mesh`` can be told to write (``format=``, ``conformap map --format``).
WRITE_FORMATS = (*FORMATS.values(), "freesurfer", "gifti")


def format_of(path: str | os.PathLike) -> str:
    """The registered format of a file name, from its suffix.

    Raises
    ------
    MeshReadError
        For an unknown suffix; the message lists the known ones.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise MeshReadError(
            f"{os.fspath(path)!s}: unknown mesh format {suffix or '(no suffix)'!r}; "
            f"conformap reads and writes {', '.join(FORMATS)}, GIFTI (.gii, .gii.gz) and FreeSurfer "
            "surfaces (lh.white, rh.sphere, ...)"
        )
    return FORMATS[suffix]


def mesh_suffix(name: str, gltf: bool = True) -> str:
    """The mesh-format suffix a file name ends with, as spelt there: ``.gii.gz``, ``.gii``, a suffix of
    :data:`FORMATS` or (``gltf``) of :data:`GLTF_SUFFIXES`; ``""`` for none (FreeSurfer's ``lh.white``).

    Examples
    --------
    >>> mesh_suffix("lh.white.surf.GII"), mesh_suffix("spot.obj"), mesh_suffix("lh.sphere"), mesh_suffix("a.glb", False)
    ('.GII', '.obj', '', '')
    """
    low = name.lower()
    for suffix in (".gii.gz", ".gii", *FORMATS, *(GLTF_SUFFIXES if gltf else ())):
        if low.endswith(suffix):
            return name[len(name) - len(suffix) :]
    return ""


def output_format(path: str | os.PathLike, forced: str | None = None) -> str:
    """The format ``write_mesh`` writes ``path`` in: ``forced``, else GIFTI for ``.gii``/``.gii.gz``,
    FreeSurfer for a name such as ``lh.sphere`` (``lh.``/``rh.`` and no mesh suffix), else by suffix.

    Raises
    ------
    MeshWriteError
        For an unknown ``forced`` format or a name that says none.
    """
    from conformap.io.neuro import is_gifti, structure_of

    if forced is not None:
        if forced not in WRITE_FORMATS:
            raise MeshWriteError(f"unknown format {forced!r}; choose one of {', '.join(WRITE_FORMATS)}")
        return forced
    if is_gifti(path):
        return "gifti"
    if Path(path).suffix.lower() not in FORMATS and structure_of(path) is not None:
        return "freesurfer"
    try:
        return format_of(path)
    except MeshReadError as exc:
        raise MeshWriteError(str(exc)) from None


def read_mesh(path: str | os.PathLike, *, mesh: str | None = None) -> MeshFile:
    """Read a triangle mesh from an OBJ, PLY, OFF, STL, glTF, GIFTI or FreeSurfer file.

    GIFTI is recognised by its name (``.gii``, ``.gii.gz``), a FreeSurfer surface by its first
    bytes (:mod:`conformap.io.neuro`; FreeSurfer files have no suffix), the others by their suffix.
    A glTF scene's meshes are merged (in the scene's order, each placed by its node's transform)
    unless ``mesh`` names one, and its vertices that glTF splits at seams (same position, other
    normal or uv) are merged back by exact position, as STL's, said in the notes with the
    corner-to-vertex map.

    Parameters
    ----------
    path : str or path-like
    mesh : str, optional
        glTF only: the node or mesh of the scene to read.

    Returns
    -------
    MeshFile
        ``V`` (n, 3) in file order, ``F`` (m, 3), and for STL the corner-to-vertex map.

    Raises
    ------
    MeshReadError
        Missing, unreadable or unparsable file, or unknown suffix.
    NotTriangleMeshError
        The file holds faces that are not triangles.
    MissingDependencyError
        meshio for PLY (but a binary one of triangles alone), OFF and STL (``pip install 'conformap[io]'``)
        or, for GIFTI and FreeSurfer, nibabel
        (``'conformap[neuro]'``) is not installed.
    """
    from conformap.io import neuro

    p = Path(path)
    if not p.is_file():
        raise MeshReadError(f"{p}: no such file" if not p.exists() else f"{p}: not a regular file")
    _check_size(p)
    if neuro.is_gifti(p):
        return neuro.read_gifti(p)
    if p.suffix.lower() in GLTF_SUFFIXES:
        return _read_gltf(p, mesh)
    if mesh is not None:
        raise MeshReadError(f"{p}: a mesh name ({mesh!r}) is for glTF scenes; this file holds one mesh")
    if p.suffix.lower() not in FORMATS and neuro.is_freesurfer(p):
        return neuro.read_freesurfer(p)
    fmt = format_of(p)
    out = _read_obj_file(p) if fmt == "obj" else _read_with_meshio(p, fmt)
    if not len(out.V):
        article = "a" if fmt == "ply" else "an"
        raise MeshReadError(f"{p}: no vertices: not {article} {fmt.upper()} mesh (an empty file, or another format)")
    return out


def _read_gltf(p: Path, name: str | None) -> MeshFile:
    """A glTF scene's triangle meshes through trimesh, placed by their nodes, merged or the one named."""
    parts = [(node, geom, V, g.faces) for node, geom, g, V in _scene_meshes(p)]
    if name is not None:
        chosen = [q for q in parts if name in (q[0], q[1])]
        if not chosen:
            names = sorted({q[0] for q in parts} | {q[1] for q in parts})
            raise MeshReadError(f"{p}: no mesh named {name!r} in the scene; it has {', '.join(names) or 'none'}")
        parts = chosen[:1]
    if not parts:
        raise MeshReadError(f"{p}: no triangle mesh in the glTF scene")
    V = as_float64(np.concatenate([q[2] for q in parts]))
    offsets = np.cumsum([0] + [len(q[2]) for q in parts[:-1]])
    F_file = np.concatenate([np.asarray(q[3], np.int64) + o for q, o in zip(parts, offsets, strict=True)])
    # glTF splits a vertex wherever its normal or uv changes: merge exact positions, first come first
    _, first, inv = np.unique(V, axis=0, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    new = rank[inv.ravel()]
    out = MeshFile(V=V[np.sort(first)], F=new[F_file], path=p, format="gltf")
    out.vertex_map = new[F_file].ravel().copy()
    what = f"{len(parts)} meshes of the scene merged" if len(parts) > 1 else f"mesh {parts[0][0]!r}"
    out.notes.append(
        f"glTF ({what}): {len(V)} stored vertices merged into {len(out.V)} by exact position "
        "(glTF splits them at seams; vertex_map gives each corner's vertex)"
    )
    return out


def _scene_meshes(p: Path) -> list:
    """A glTF scene's triangle meshes through trimesh, ``(node, geometry name, trimesh, vertices
    placed by the node's transform)`` each, in the scene's order."""
    trimesh = require("trimesh", extra="texture", feature="reading glTF")
    try:
        scene = trimesh.load(str(p), force="scene", process=False)
        out = []
        for node in scene.graph.nodes_geometry:
            transform, geom = scene.graph[node]
            g = scene.geometry[geom]
            if isinstance(g, trimesh.Trimesh) and len(g.faces):
                out.append((node, geom, g, trimesh.transform_points(np.asarray(g.vertices), transform)))
        return out
    except Exception as exc:  # trimesh's loaders raise many types on a damaged file
        raise unreadable(p, "glTF", exc) from None


def gltf_texture(path: str | os.PathLike, mesh: str | None = None):
    """The texture a glTF file holds on its mesh: ``(V, F, UV, image)`` as stored (vertices split at
    seams, placed by the node), or None when the file's mesh has no texture coordinates and image,
    or the file is not glTF (by its suffix, :data:`GLTF_SUFFIXES`).

    A scene of several meshes counts only when one of them is textured, or ``mesh`` names it.
    """
    p, found = Path(path), []
    if p.suffix.lower() not in GLTF_SUFFIXES:
        return None
    for node, geom, g, V in _scene_meshes(p):
        uv = getattr(g.visual, "uv", None)
        material = getattr(g.visual, "material", None)
        image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
        if mesh in (None, node, geom) and uv is not None and image is not None:
            try:
                pixels = np.asarray(image.convert("RGB"))
            except Exception as exc:  # (an embedded image that does not decode)
                raise unreadable(p, "glTF", exc) from None
            found.append((V, np.asarray(g.faces, np.int64), np.asarray(uv, float), pixels))
    return found[0] if len(found) == 1 else None


def _read_with_meshio(p: Path, fmt: str) -> MeshFile:
    """PLY, OFF and STL through meshio's reader for the format, after the checks it needs (a binary PLY
    of triangles alone through :func:`_read_binary_ply_triangles`)."""
    arrays = _read_binary_ply_triangles(p) if fmt == "ply" else None
    if arrays is not None:
        return MeshFile(V=arrays[0], F=arrays[1], path=p, format=fmt)
    meshio = require("meshio", extra="io", feature="reading mesh files")
    if fmt in _PRECHECKS:
        _PRECHECKS[fmt](p)
    try:
        # The format's own reader: meshio.read() prints and calls sys.exit() on a parse error.
        with np.errstate(over="ignore"):  # meshio's binary-STL size test overflows on text files
            m = getattr(meshio, fmt).read(str(p))
    except ConformapError:
        raise
    except Exception as exc:  # meshio raises many types (ReadError, ValueError, IndexError, ...)
        if "triangular faces" in str(exc):  # meshio's OFF reader on polygons: readable, not triangles
            raise NotTriangleMeshError(
                f"{p}: holds faces that are not triangles; conformap maps triangle meshes (triangulate first)"
            ) from None
        raise unreadable(p, fmt.upper(), exc) from None
    tris = [c.data for c in m.cells if c.type == "triangle"]
    other = {c.type: len(c.data) for c in m.cells if c.type != "triangle"}
    if other:
        what = ", ".join(f"{n} {t}" for t, n in other.items())
        raise NotTriangleMeshError(
            f"{p}: holds {what} cells besides triangles; conformap maps triangle meshes (triangulate first)"
        )
    V = as_float64(m.points)
    F = np.concatenate(tris).astype(np.int64) if tris else np.zeros((0, 3), np.int64)
    out = MeshFile(V=V, F=F, path=p, format=fmt)
    if fmt == "stl":
        out.vertex_map = F.ravel().copy()
        out.notes.append(
            f"STL stores no shared vertices: merged {3 * len(F)} triangle corners into {len(V)} vertices "
            "by exact position (vertex_map gives each corner's vertex)"
        )
    return out


#: Largest mesh file read, in GiB (``CONFORMAP_MAX_FILE_GB`` changes it): a 30-million-vertex OBJ
#: takes about 2; a bigger file named like a mesh is refused at once instead of filling the memory.
MAX_FILE_GB = 2.0


def _check_size(p: Path) -> None:
    limit = float(os.environ.get("CONFORMAP_MAX_FILE_GB", MAX_FILE_GB))
    size = p.stat().st_size
    if size > limit * 2**30:
        raise MeshReadError(
            f"{p}: {size / 2**30:.1f} GiB, more than the {limit:g} GiB conformap reads "
            "(set CONFORMAP_MAX_FILE_GB to read it, with about ten times its size in memory)"
        )


def _read_obj_file(p: Path) -> MeshFile:
    """OBJ through conformap's own reader: meshio's mishandles valid OBJ (see conformap.io.obj)."""
    from conformap.io.obj import read_obj

    try:
        V, F, notes = read_obj(p)
    except ConformapError:
        raise
    except (OSError, UnicodeError, MemoryError) as exc:
        raise MeshReadError(f"{p}: cannot read as OBJ: {type(exc).__name__}: {exc}") from None
    return MeshFile(V=V, F=F, path=p, format="obj", notes=notes)


#: Bytes in which a PLY header must end (``end_header``); real headers take a few hundred.
PLY_HEADER_MAX = 65536


def _check_ply_header(p: Path) -> None:
    """A PLY file whose header never ends is an error (meshio's reader waited for it forever)."""
    with open(p, "rb") as fh:
        head = fh.read(PLY_HEADER_MAX)
    if b"end_header" not in head:
        raise MeshReadError(
            f"{p}: cannot read as PLY: no end_header in its first {len(head)} bytes (truncated, or not PLY)"
        )


#: PLY's scalar types by both their names, as numpy's (the byte order is the file's).
PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_PLY_ORDER = {"binary_little_endian": "<", "binary_big_endian": ">"}


def _ply_header(head: bytes):
    """A binary PLY header's byte order, its elements ``(name, count, properties)`` and where it ends;
    None for anything else (ASCII, a version other than 1.0, a line it does not know)."""
    end = head.find(b"end_header")
    stop = head.find(b"\n", end) if end >= 0 else -1
    if not head.startswith(b"ply") or stop < 0:
        return None
    try:
        lines = [line.split() for line in head[:end].decode("ascii").splitlines()[1:]]
    except UnicodeDecodeError:
        return None
    elements: list[tuple[str, int, list[list[str]]]] = []
    order = None
    for words in lines:
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) == 3 and words[2] == "1.0":
            order = _PLY_ORDER.get(words[1])
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            elements[-1][2].append(words[1:])
        else:
            return None
    return None if order is None else (order, elements, stop)


def _read_binary_ply_triangles(p: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """``V`` (float64) and ``F`` (int64) of a binary PLY holding vertices and triangles alone, read as
    numpy records; None for any other PLY, which meshio reads (or names what is wrong with it).

    meshio parses a binary PLY's faces one by one in Python, many times slower. Taken only where
    the header declares exactly a ``vertex`` element of scalar properties with ``x``, ``y`` and
    ``z`` and then a ``face`` element of one list property
    (``vertex_indices`` or ``vertex_index``), the file's size is exactly what that many records of
    triangles take, and every face's count is 3.
    """
    with open(p, "rb") as fh:
        head = fh.read(PLY_HEADER_MAX)
    header = _ply_header(head)
    if header is None:
        return None
    order, elements, stop = header
    if [e[0] for e in elements] != ["vertex", "face"]:
        return None
    (_, nv, vprops), (_, nf, fprops) = elements
    names = [w[1] for w in vprops if len(w) == 2]
    if len(names) != len(vprops) or any(w[0] not in PLY_TYPES for w in vprops) or len(set(names)) != len(names):
        return None
    face = fprops[0] if len(fprops) == 1 else []
    if not {"x", "y", "z"} <= set(names) or len(face) != 4 or face[0] != "list":
        return None
    count, index = PLY_TYPES.get(face[1], "f"), PLY_TYPES.get(face[2], "f")
    if face[3] not in ("vertex_indices", "vertex_index") or "f" in (count[0], index[0]):
        return None
    vertex = np.dtype([(n, order + PLY_TYPES[t]) for t, n in vprops])
    triangle = np.dtype([("count", order + count), ("index", order + index, (3,))])
    start = stop + 1
    if p.stat().st_size != start + nv * vertex.itemsize + nf * triangle.itemsize:
        return None
    with open(p, "rb") as fh:
        fh.seek(start)
        vertices = np.fromfile(fh, dtype=vertex, count=nv)
        faces = np.fromfile(fh, dtype=triangle, count=nf)
    if len(vertices) != nv or len(faces) != nf or np.any(faces["count"] != 3):
        return None
    V = np.stack([vertices[k].astype(np.float64) for k in "xyz"], axis=1)
    return V, faces["index"].astype(np.int64)


def _check_binary_stl(p: Path) -> None:
    """A binary STL whose triangle count disagrees with its size is an error saying so (meshio then
    took it for ASCII and found no vertices). ASCII files start with ``solid`` and are text."""
    size = p.stat().st_size
    with open(p, "rb") as fh:
        head = fh.read(84)
    if len(head) < 84 or (head.startswith(b"solid") and b"\x00" not in head[:80]):
        return
    count = int.from_bytes(head[80:84], "little")
    if 84 + 50 * count != size:
        raise MeshReadError(
            f"{p}: binary STL header says {count} triangles ({84 + 50 * count} bytes) but the file has {size} bytes: "
            "truncated or corrupt"
        )


def _check_off_counts(p: Path) -> None:
    """An OFF file whose ``OFF`` line is followed by no counts line (blank and ``#`` lines alone) is
    an error (meshio's reader waited for that line forever). Read as meshio reads it, as text."""
    with open(p, errors="replace") as fh:
        if fh.readline().strip() != "OFF":
            return  # (meshio's reader names that itself)
        for line in fh:
            if line.strip() and line.strip()[0] != "#":
                return
    raise MeshReadError(f"{p}: cannot read as OFF: no counts line (vertices faces edges) after OFF: truncated")


#: Checks before meshio reads a format: what its reader would misread or hang on.
_PRECHECKS = {"stl": _check_binary_stl, "ply": _check_ply_header, "off": _check_off_counts}


def _checked_arrays(p: Path, V: Any, F: Any, point_data: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """``V`` and ``F`` as arrays a file can hold and conformap read back, or a MeshWriteError naming
    what is wrong (with counts and the first offending indices)."""
    V, F = np.asarray(V), np.asarray(F)
    if V.ndim != 2 or V.shape[1:] != (3,) or V.dtype.kind not in "iuf":
        raise MeshWriteError(f"{p}: vertices must be an (n, 3) array of numbers, got shape {V.shape} of {V.dtype}")
    if F.ndim != 2 or F.shape[1:] != (3,) or (F.size and F.dtype.kind not in "iu"):
        raise MeshWriteError(f"{p}: faces must be an (m, 3) array of integers, got shape {F.shape} of {F.dtype}")
    bad = np.flatnonzero(~np.isfinite(V).all(axis=1))
    if bad.size:
        raise MeshWriteError(f"{p}: {bad.size} vertices have non-finite coordinates (first: {bad[:5].tolist()})")
    out = np.flatnonzero(((F < 0) | (F >= len(V))).any(axis=1)) if F.size else np.zeros(0, int)
    if out.size:
        raise MeshWriteError(
            f"{p}: {out.size} faces name vertices outside 0 to {len(V) - 1} (first: {out[:5].tolist()})"
        )
    for name, values in (point_data or {}).items():
        if len(np.asarray(values)) != len(V):
            raise MeshWriteError(f"{p}: point data {name!r} has {len(values)} values for {len(V)} vertices")
    return V, F


def write_mesh(
    path: str | os.PathLike,
    V: np.ndarray,
    F: np.ndarray,
    *,
    point_data: dict[str, np.ndarray] | None = None,
    format: str | None = None,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write a triangle mesh atomically, in the format its name says (:func:`output_format`).

    Parameters
    ----------
    path : str or path-like
        Target; its suffix picks the format (see :data:`FORMATS`), ``.gii`` GIFTI, a name
        like ``lh.sphere`` FreeSurfer.
    V : (n, 3) float array
    F : (m, 3) int array
    point_data : dict of str to (n,) arrays, optional
        Per-vertex values, kept by formats that store them (PLY); ignored by the others.
    format : str, optional
        One of :data:`WRITE_FORMATS`, whatever the name.
    meta : dict, optional
        A :class:`MeshFile`'s ``meta``: FreeSurfer's ``volume_info`` and GIFTI's metadata are
        written back; ``structure`` and ``geometric_type`` (default ``"Spherical"``) for GIFTI.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    MeshWriteError
        For arrays no mesh file holds (not (n, 3) vertices and (m, 3) faces, non-finite
        coordinates, faces naming missing vertices), or if writing fails; the target is then
        untouched and no temporary file remains.
    """
    from conformap.io import neuro

    p = Path(path)
    fmt = output_format(p, format)
    V, F = _checked_arrays(p, V, F, point_data)
    meta = meta or {}
    if fmt == "freesurfer":
        return neuro.write_freesurfer(p, V, F, volume_info=meta.get("volume_info"))
    if fmt == "gifti":
        return neuro.write_gifti(
            p,
            V,
            F,
            structure=meta.get("structure"),
            meta=meta.get("gifti"),
            geometric_type=meta.get("geometric_type", "Spherical"),
        )
    if fmt == "obj":  # (conformap's own writer: exact, reproducible, no meshio needed)
        from conformap.io.obj import obj_bytes

        return write_bytes(p, obj_bytes(V, F), what="OBJ")
    meshio = require("meshio", extra="io", feature="writing mesh files")
    pd: dict[str, Any] = {}
    if point_data and fmt == "ply":
        pd = {k: np.asarray(v, dtype=np.float64) for k, v in point_data.items()}
    F = np.asarray(F, dtype=np.int64)
    if len(V) < 2**31:  # PLY has no 64-bit integers (meshio would warn and cast)
        F = F.astype(np.int32)
    mesh = meshio.Mesh(np.asarray(V, dtype=np.float64), [("triangle", F)], point_data=pd)
    kw = {"binary": True} if fmt == "stl" else {}
    return atomic_write(p, lambda tmp: getattr(meshio, fmt).write(tmp, mesh, **kw), what=fmt.upper())
