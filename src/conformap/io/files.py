"""Files: the mesh a reader returns, and writes that never leave a partial or clobbered file.

A file is written under a temporary name in the target's folder and renamed over the target only
once complete (a set of files is one :class:`conformap.io.outputs.OutputSet`).
"""

from __future__ import annotations

import json
import math
import os
import stat
import struct
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from conformap._exceptions import MeshReadError, MeshWriteError

__all__ = ["MeshFile", "atomic_write", "check_writable", "write_bytes", "json_text"]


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
        ``"obj"``, ``"ply"``, ``"off"``, ``"stl"``, ``"freesurfer"`` or ``"gifti"``.
    vertex_map : (3m,) int array or None
        STL only: the vertex each stored triangle corner was merged into
        (corner ``3*f + k`` of the file is vertex ``vertex_map[3*f + k]``).
    notes : list of str
        Anything the reader changed or noticed, for reports.
    meta : dict
        What a neuroimaging format carries besides the mesh (:mod:`conformap.io.neuro`):
        FreeSurfer's ``volume_info``, GIFTI's metadata, the hemisphere's ``structure``.
    """

    V: np.ndarray
    F: np.ndarray
    path: Path
    format: str
    vertex_map: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)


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
    if p.exists() and read_only(p):
        raise MeshWriteError(f"{p}: is read-only; refusing to replace it (make it writable or choose another name)")
    fd, tmp = _temporary(p)
    os.close(fd)
    try:
        write(tmp)
        _keep_mode(tmp, p)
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


def _temporary(p: Path, prefix: str | None = None) -> tuple[int, str]:
    """A new temporary file beside ``p`` (``.NAME.*.tmp``): its descriptor and name.

    Raises
    ------
    MeshWriteError
        If the folder is missing or a file cannot be created in it (permissions, a read-only disk).
    """
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise MeshWriteError(f"{p}: folder {folder} does not exist")
    try:
        return tempfile.mkstemp(dir=folder, prefix=prefix or f".{p.name}.", suffix=".tmp")
    except OSError as exc:
        raise MeshWriteError(f"{p}: cannot write in folder {folder}: {exc.strerror or exc}") from None


def _keep_mode(tmp: str, target: Path) -> None:
    """mkstemp makes 0600: give the file the mode of the one it replaces, or else what the umask
    allows, as a plain open would."""
    if target.exists():
        os.chmod(tmp, stat.S_IMODE(target.stat().st_mode))
        return
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)


def read_only(p: Path) -> bool:
    """Is ``p`` a file nobody may write (no write bit in its mode), or one this user may not?"""
    mode = p.stat().st_mode
    return not mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH) or not os.access(p, os.W_OK)


def unreadable(path: str | os.PathLike, what: str, exc: BaseException) -> MeshReadError:
    """The error for a file a reader library failed on, in words a user can act on rather than
    the library's exception (an IndexError on an empty file, an AssertionError on a broken one)."""
    if isinstance(exc, FileNotFoundError):
        missing = Path(exc.filename or str(exc).strip("'\"") or "a file").name
        why = f"it names {missing}, which is not there (a .gltf keeps its buffers beside it; a .glb holds them)"
    elif isinstance(exc, IndexError | EOFError | struct.error) or Path(path).exists() and not Path(path).stat().st_size:
        why = "it is empty or cut short"
    elif isinstance(exc, AssertionError):
        why = f"it breaks the format's rules{': ' + str(exc) if str(exc) else ''}"
    else:
        # (numpy's loadtxt lists every bad row, 321 lines for a PLY whose count is wrong: two kept)
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        more = f" (and {len(lines) - 2} more)" if len(lines) > 2 else ""
        why = " ".join(lines[:2]) + more if lines else type(exc).__name__
    return MeshReadError(f"{path}: cannot read as {what}: {why}")


def check_writable(path: str | os.PathLike) -> Path:
    """The folder ``path`` would be written in, after making sure a file can be created there.

    Commands call it before any work, so an unwritable output fails in a second, not after the map.

    Raises
    ------
    MeshWriteError
        If the folder is missing or a file cannot be created in it (permissions, a read-only disk).
    """
    p = Path(path)
    fd, probe = _temporary(p, prefix=".conformap-probe-")
    os.close(fd)
    os.unlink(probe)
    return Path(probe).parent


def write_bytes(path: str | os.PathLike, data: bytes, *, what: str = "file") -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data), what=what)


def json_text(obj: Any) -> str:
    """Strict JSON of a report (indented): figures that are not finite (a collapsed triangle's log area
    ratio) are ``null``, since ``NaN`` and ``Infinity`` are not JSON and strict parsers (``jq``) reject them.

    Examples
    --------
    >>> print(json_text({"mean": float("inf"), "max": [1.5, float("nan")]}))
    {
      "mean": null,
      "max": [
        1.5,
        null
      ]
    }
    """

    def finite(x: Any) -> Any:
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: finite(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [finite(v) for v in x]
        return x

    return json.dumps(finite(obj), indent=2, allow_nan=False)
