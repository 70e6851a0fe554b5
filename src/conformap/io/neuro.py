"""FreeSurfer and GIFTI surfaces in and out, through nibabel (the ``neuro`` extra).

FreeSurfer surfaces (``lh.white``, ``rh.pial``, ``lh.sphere``, ...) are binary triangle files
without a suffix, recognised by their first three bytes; their ``volume_info`` (the scanner
geometry) is kept. GIFTI surfaces (``.surf.gii``, also gzipped as ``.gii.gz``) keep their
metadata, and the side (``CortexLeft`` / ``CortexRight``) is read from it or from an ``lh``/``rh``
file name. Spheres are written the way the field expects: FreeSurfer at radius 100 (the
``?h.sphere`` convention) with the input's ``volume_info`` and a fixed creation stamp (nibabel's
default looks up the user name, which fails in some containers); GIFTI with the point-set and
triangle intents, ``AnatomicalStructurePrimary`` and ``GeometricType = Spherical``.

Examples
--------
>>> import tempfile, os, numpy as np
>>> from conformap import gallery
>>> V, F = gallery.icosphere(1)
>>> path = os.path.join(tempfile.mkdtemp(), "lh.sphere")
>>> _ = write_freesurfer(path, 100 * V, F)
>>> mf = read_freesurfer(path)
>>> bool(np.allclose(np.linalg.norm(mf.V, axis=1), 100, atol=1e-4)), mf.F.shape == F.shape
(True, True)
"""

from __future__ import annotations

import gzip
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from conformap._exceptions import MeshReadError, MeshWriteError
from conformap._numeric import as_float64
from conformap._optional import require

__all__ = [
    "FREESURFER_MAGIC",
    "SPHERE_RADIUS",
    "is_freesurfer",
    "is_gifti",
    "read_freesurfer",
    "read_gifti",
    "write_freesurfer",
    "write_gifti",
    "structure_of",
    "read_overlay",
    "write_overlay",
]

#: The first three bytes of a FreeSurfer triangle surface file, and of a morphometry file
#: (``lh.curv``, ``lh.sulc``, ``lh.thickness``: the "new" curvature format).
FREESURFER_MAGIC = b"\xff\xff\xfe"
MORPH_MAGIC = b"\xff\xff\xff"
#: The radius of FreeSurfer's spheres (``?h.sphere``, ``?h.sphere.reg``).
SPHERE_RADIUS = 100.0
#: Written into every FreeSurfer file instead of nibabel's user-and-time stamp.
STAMP = "created by conformap"
STRUCTURES = {"lh": "CortexLeft", "rh": "CortexRight"}


def is_freesurfer(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a FreeSurfer triangle surface (by content, whatever its name)."""
    return _magic(path) == FREESURFER_MAGIC


def _magic(path: str | os.PathLike) -> bytes:
    """A file's first three bytes (empty if it cannot be read)."""
    try:
        with open(path, "rb") as f:
            return f.read(3)
    except OSError:
        return b""


def _write_bytes_gz(path: str | os.PathLike, data: bytes, what: str, gz_suffix: str = ".gz"):
    """Write ``data`` atomically, gzipped when ``path`` ends in ``gz_suffix`` (mtime 0: the same bytes every run)."""
    from conformap.io.files import write_bytes

    if str(path).lower().endswith(gz_suffix):
        data = gzip.compress(data, mtime=0)
    return write_bytes(path, data, what=what)


def is_gifti(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a GIFTI file (``.gii`` or ``.gii.gz``)."""
    name = Path(path).name.lower()
    return name.endswith(".gii") or name.endswith(".gii.gz")


def structure_of(path: str | os.PathLike, meta: dict[str, Any] | None = None) -> str | None:
    """``CortexLeft`` / ``CortexRight`` from GIFTI metadata or an ``lh.`` / ``rh.`` file name, else None."""
    if meta and meta.get("AnatomicalStructurePrimary"):
        return str(meta["AnatomicalStructurePrimary"])
    m = re.match(r"^(lh|rh)[._]", Path(path).name.lower())
    return STRUCTURES[m.group(1)] if m else None


def read_freesurfer(path: str | os.PathLike):
    """A FreeSurfer surface as a :class:`conformap.io.MeshFile` (``meta["volume_info"]`` kept).

    Raises
    ------
    MeshReadError
        For a truncated or otherwise unreadable file.
    """
    from conformap.io.files import MeshFile, unreadable

    fsio = require("nibabel.freesurfer.io", extra="neuro", package="nibabel", feature="reading FreeSurfer surfaces")
    try:
        with warnings.catch_warnings():  # ("No volume information contained in the file": meta says so)
            warnings.simplefilter("ignore", UserWarning)
            V, F, volume_info, stamp = fsio.read_geometry(str(path), read_metadata=True, read_stamp=True)
    except Exception as exc:  # nibabel raises ValueError, struct errors, ... on bad files
        raise unreadable(path, "a FreeSurfer surface", exc) from None
    meta = {"volume_info": dict(volume_info) if volume_info else {}, "stamp": stamp}
    meta["structure"] = structure_of(path)
    return MeshFile(V=as_float64(V), F=np.asarray(F, dtype=np.int64), path=Path(path), format="freesurfer", meta=meta)


def read_gifti(path: str | os.PathLike):
    """A GIFTI surface as a :class:`conformap.io.MeshFile` (``meta["gifti"]``: the file's and the points' metadata).

    Raises
    ------
    MeshReadError
        If the file is unreadable or holds no point set and triangles.
    """
    from conformap.io.files import MeshFile, unreadable

    nib = require("nibabel", extra="neuro", feature="reading GIFTI surfaces")
    try:
        img = nib.load(str(path))
        points = [d for d in img.darrays if d.intent == nib.nifti1.intent_codes["NIFTI_INTENT_POINTSET"]]
        tris = [d for d in img.darrays if d.intent == nib.nifti1.intent_codes["NIFTI_INTENT_TRIANGLE"]]
    except Exception as exc:
        raise unreadable(path, "GIFTI", exc) from None
    if len(points) != 1 or len(tris) != 1:
        raise MeshReadError(
            f"{path}: a GIFTI surface needs one point set and one triangle array; found {len(points)} and {len(tris)}"
        )
    meta = {**dict(img.meta), **dict(points[0].meta)}
    out = {"gifti": meta, "structure": structure_of(path, meta)}
    return MeshFile(
        V=as_float64(points[0].data),
        F=np.asarray(tris[0].data, dtype=np.int64),
        path=Path(path),
        format="gifti",
        meta=out,
    )


def write_freesurfer(path: str | os.PathLike, V: np.ndarray, F: np.ndarray, *, volume_info: dict | None = None):
    """Write a FreeSurfer triangle surface atomically (float32 coordinates, the fixed :data:`STAMP`).

    Parameters
    ----------
    path : str or path-like
    V : (n, 3) float array
    F : (m, 3) int array
    volume_info : dict, optional
        The scanner geometry to keep (from :func:`read_freesurfer`'s ``meta["volume_info"]``).

    Returns
    -------
    pathlib.Path
    """
    from conformap.io.files import atomic_write

    fsio = require("nibabel.freesurfer.io", extra="neuro", package="nibabel", feature="writing FreeSurfer surfaces")
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F)
    info = volume_info or None
    return atomic_write(
        path,
        lambda tmp: fsio.write_geometry(tmp, V, F, create_stamp=STAMP, volume_info=info),
        what="FreeSurfer surface",
    )


def write_gifti(
    path: str | os.PathLike,
    V: np.ndarray,
    F: np.ndarray,
    *,
    structure: str | None = None,
    geometric_type: str = "Spherical",
    meta: dict[str, Any] | None = None,
):
    """Write a GIFTI surface atomically: a float32 point set and int32 triangles, with their metadata.

    Parameters
    ----------
    path : str or path-like
        ``.gii`` (``.gii.gz``: gzipped).
    V : (n, 3) float array
    F : (m, 3) int array
    structure : str, optional
        ``AnatomicalStructurePrimary`` (``CortexLeft``, ``CortexRight``); default from ``meta``
        or the file name.
    geometric_type : str
        ``GeometricType`` of the point set (``Spherical`` for a sphere, ``Anatomical`` ...).
    meta : dict, optional
        The input's metadata to keep (from :func:`read_gifti`'s ``meta["gifti"]``).

    Returns
    -------
    pathlib.Path
    """
    nib = require("nibabel", extra="neuro", feature="writing GIFTI surfaces")
    if not is_gifti(path):
        raise MeshWriteError(f"{path}: a GIFTI file name ends in .gii or .gii.gz")
    kept = dict(meta or {})
    structure = structure or structure_of(path, kept)
    point_meta = {k: str(v) for k, v in kept.items()}
    point_meta["GeometricType"] = geometric_type
    if structure:
        point_meta["AnatomicalStructurePrimary"] = structure
    points = nib.gifti.GiftiDataArray(
        np.asarray(V, dtype=np.float32),
        intent="NIFTI_INTENT_POINTSET",
        datatype="NIFTI_TYPE_FLOAT32",
        meta=nib.gifti.GiftiMetaData(point_meta),
    )
    tris = nib.gifti.GiftiDataArray(
        np.asarray(F, dtype=np.int32), intent="NIFTI_INTENT_TRIANGLE", datatype="NIFTI_TYPE_INT32"
    )
    return _write_bytes_gz(path, nib.gifti.GiftiImage(darrays=[points, tris]).to_bytes(), "GIFTI surface")


def overlay_format(path: str | os.PathLike) -> str:
    """``"npy"``, ``"txt"``, ``"mgh"``, ``"gifti"`` by name, else ``"morph"`` (FreeSurfer morphometry)."""
    name = Path(path).name.lower()
    for suffix, fmt in ((".npy", "npy"), (".txt", "txt"), (".mgh", "mgh"), (".mgz", "mgh")):
        if name.endswith(suffix):
            return fmt
    return "gifti" if is_gifti(path) else "morph"


def read_overlay(path: str | os.PathLike, n: int | None = None) -> np.ndarray:
    """One value per vertex from a file: FreeSurfer morphometry (``lh.curv``, ``lh.sulc``, ``lh.thickness``;
    found by content), ``.mgh``/``.mgz``, GIFTI shape or func (``.shape.gii``), ``.npy`` or ``.txt``.

    Parameters
    ----------
    path : str or path-like
    n : int, optional
        The surface's vertex count: another length is an error naming both.

    Returns
    -------
    values : (k,) float array

    Raises
    ------
    MeshReadError
        Missing or unreadable file, or a length that does not match ``n``.
    """
    p = Path(path)
    if not p.is_file():
        raise MeshReadError(f"{p}: no such file")
    fmt = overlay_format(p)
    try:
        if fmt == "npy":
            values = np.load(p)
        elif fmt == "txt":
            values = np.loadtxt(p, ndmin=1)
        else:
            nib = require("nibabel", extra="neuro", feature=f"reading {fmt} overlays")
            if fmt == "morph":
                if _magic(p) != MORPH_MAGIC:
                    raise ValueError("not a FreeSurfer morphometry file (nor .npy, .txt, .mgh, .mgz, .gii)")
                values = nib.freesurfer.read_morph_data(str(p))
            elif fmt == "mgh":
                values = np.asarray(nib.load(str(p)).get_fdata())
            else:
                values = np.asarray(nib.load(str(p)).darrays[0].data)
    except MeshReadError:
        raise
    except Exception as exc:
        raise MeshReadError(f"{p}: cannot read per-vertex values ({type(exc).__name__}: {exc})") from None
    values = as_float64(values).ravel()
    if n is not None and values.shape != (n,):
        raise MeshReadError(f"{p}: {values.size} values for a surface with {n} vertices")
    return values


def write_overlay(path: str | os.PathLike, values: np.ndarray, *, structure: str | None = None):
    """Write one value per vertex atomically, in the format the name says (see :func:`overlay_format`).

    FreeSurfer morphometry and MGH store float32; GIFTI is a shape array (``NIFTI_INTENT_SHAPE``)
    with ``AnatomicalStructurePrimary`` when known.

    Returns
    -------
    pathlib.Path
    """
    import io as _io

    from conformap.io.files import atomic_write, write_bytes

    values = np.asarray(values, dtype=float).ravel()
    fmt = overlay_format(path)
    if fmt == "npy":
        buf = _io.BytesIO()
        np.save(buf, values)
        return write_bytes(path, buf.getvalue(), what="NumPy overlay")
    if fmt == "txt":
        return write_bytes(path, "".join(f"{v!r}\n" for v in values.tolist()).encode(), what="text overlay")
    nib = require("nibabel", extra="neuro", feature=f"writing {fmt} overlays")
    if fmt == "morph":

        def write(tmp):
            with open(tmp, "wb") as f:
                nib.freesurfer.write_morph_data(f, values.astype(np.float32))

        return atomic_write(path, write, what="FreeSurfer morphometry")
    if fmt == "mgh":
        img = nib.MGHImage(values.astype(np.float32).reshape(-1, 1, 1), np.eye(4))
        return _write_bytes_gz(path, img.to_bytes(), "MGH overlay", gz_suffix=".mgz")
    structure = structure or structure_of(path)
    meta = {"AnatomicalStructurePrimary": structure} if structure else {}
    arr = nib.gifti.GiftiDataArray(
        values.astype(np.float32),
        intent="NIFTI_INTENT_SHAPE",
        datatype="NIFTI_TYPE_FLOAT32",
        meta=nib.gifti.GiftiMetaData(meta),
    )
    # the side in the file's metadata and in the array's, as Connectome Workbench writes metric files
    img = nib.gifti.GiftiImage(darrays=[arr], meta=nib.gifti.GiftiMetaData(meta))
    return _write_bytes_gz(path, img.to_bytes(), "GIFTI overlay")
