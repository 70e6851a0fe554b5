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
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._exceptions import ConformapError, MeshReadError, MeshWriteError, NotTriangleMeshError
from ._optional import require

__all__ = ["FORMATS", "MeshFile", "read_mesh", "write_mesh", "format_of", "atomic_write", "write_bytes"]

#: Registry: file suffix -> meshio format name. The CLI's help is built from it.
FORMATS: dict[str, str] = {".obj": "obj", ".ply": "ply", ".off": "off", ".stl": "stl"}


@dataclass
class MeshFile:
    """A triangle mesh read from a file.

    Attributes
    ----------
    V : (n, 3) float array
        Vertices in file order.
    F : (m, 3) int array
        Triangles in file order.
    path : pathlib.Path
    format : str
        ``"obj"``, ``"ply"``, ``"off"`` or ``"stl"``.
    vertex_map : (3m,) int array or None
        STL only: the vertex each stored triangle corner was merged into
        (corner ``3*f + k`` of the file is vertex ``vertex_map[3*f + k]``).
    notes : list of str
        Anything the reader changed or noticed, for reports.
    """

    V: np.ndarray
    F: np.ndarray
    path: Path
    format: str
    vertex_map: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)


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
            f"conformap reads and writes {', '.join(FORMATS)}"
        )
    return FORMATS[suffix]


def read_mesh(path: str | os.PathLike) -> MeshFile:
    """Read a triangle mesh from an OBJ, PLY, OFF or STL file.

    Parameters
    ----------
    path : str or path-like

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
        meshio is not installed (``pip install 'conformap[io]'``).
    """
    p = Path(path)
    fmt = format_of(p)
    if not p.is_file():
        raise MeshReadError(f"{p}: no such file" if not p.exists() else f"{p}: not a regular file")
    meshio = require("meshio", extra="io", feature="reading mesh files")
    try:
        # The format's own reader: meshio.read() prints and calls sys.exit() on a parse error.
        with np.errstate(over="ignore"):  # meshio's binary-STL size test overflows on text files
            m = getattr(meshio, fmt).read(str(p))
    except ConformapError:
        raise
    except Exception as exc:  # meshio raises many types (ReadError, ValueError, IndexError, ...)
        raise MeshReadError(f"{p}: cannot read as {fmt.upper()}: {type(exc).__name__}: {exc}") from None
    tris = [c.data for c in m.cells if c.type == "triangle"]
    other = {c.type: len(c.data) for c in m.cells if c.type != "triangle"}
    if other:
        what = ", ".join(f"{n} {t}" for t, n in other.items())
        raise NotTriangleMeshError(
            f"{p}: holds {what} cells besides triangles; conformap maps triangle meshes (triangulate first)"
        )
    V = np.asarray(m.points, dtype=np.float64)
    F = np.concatenate(tris).astype(np.int64) if tris else np.zeros((0, 3), np.int64)
    out = MeshFile(V=V, F=F, path=p, format=fmt)
    if fmt == "stl":
        out.vertex_map = F.ravel().copy()
        out.notes.append(
            f"STL stores no shared vertices: merged {3 * len(F)} triangle corners into {len(V)} vertices "
            "by exact position (vertex_map gives each corner's vertex)"
        )
    return out


def write_mesh(
    path: str | os.PathLike,
    V: np.ndarray,
    F: np.ndarray,
    *,
    point_data: dict[str, np.ndarray] | None = None,
) -> Path:
    """Write a triangle mesh atomically, in the format its suffix names.

    Parameters
    ----------
    path : str or path-like
        Target; its suffix picks the format (see :data:`FORMATS`).
    V : (n, 3) float array
    F : (m, 3) int array
    point_data : dict of str to (n,) arrays, optional
        Per-vertex values, kept by formats that store them (PLY); ignored by the others.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    MeshWriteError
        If writing fails; the target is then untouched and no temporary file remains.
    """
    p = Path(path)
    try:
        fmt = format_of(p)
    except MeshReadError as exc:
        raise MeshWriteError(str(exc)) from None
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


def atomic_write(path: str | os.PathLike, write: Callable[[str], Any], *, what: str = "file") -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    Readers never see a half-written file and a failure leaves ``path`` as it was.

    Parameters
    ----------
    path : str or path-like
    write : callable taking the temporary file name
    what : str
        Name of the format, for the error message.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    MeshWriteError
        If the folder is missing or ``write`` fails; no temporary file remains.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise MeshWriteError(f"{p}: folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        os.replace(tmp, p)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, Exception):
            raise MeshWriteError(f"{p}: cannot write {what}: {type(exc).__name__}: {exc}") from None
        raise
    return p


def write_bytes(path: str | os.PathLike, data: bytes, *, what: str = "file") -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data), what=what)
