"""Reading Wavefront OBJ triangle meshes: vertices in file order, every valid OBJ spelling accepted.

meshio's reader (used before) lost the first vertex after a UTF-8 byte-order mark, rejected valid
files (relative indices ``f -4 -2 -3``, ``v x y z w``, ``v x y z r g b``) and raised a bare
OverflowError on a huge index. Here: the mark is skipped; the first three numbers of a ``v`` line
are its position (weights and colours ignored); ``f`` corners are ``v``, ``v/vt``, ``v//vn`` or
``v/vt/vn``, 1-based or negative (relative to the vertices read so far); texture coordinates,
normals, groups, materials and smoothing lines are ignored, as are ``l`` and ``p`` elements (said
in the notes). Whole-file parsing in numpy where every line is plain (the usual case), a line by
line pass otherwise; any problem is a :class:`~conformap.MeshReadError` naming the line.
"""

from __future__ import annotations

import numpy as np

from ._exceptions import MeshReadError, NotTriangleMeshError

__all__ = ["read_obj", "obj_bytes"]

BOM = b"\xef\xbb\xbf"
#: Bytes at the start of a file checked for NUL bytes (a binary file, not OBJ text).
SNIFF_BYTES = 4096


def read_obj(path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Vertices (n, 3) float, triangles (m, 3) int64 (0-based) and notes, from an OBJ file.

    Raises
    ------
    MeshReadError
        Binary data, an unparsable number, an index 0 or beyond int64.
    NotTriangleMeshError
        A face with other than three corners.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "t.obj"
    >>> _ = p.write_text("v 0 0 0\\nv 1 0 0 1\\nv 0 1 0\\nf 1/1 -2 -1\\n")
    >>> V, F, notes = read_obj(p)
    >>> V.shape, F.tolist()
    ((3, 3), [[0, 1, 2]])
    """
    with open(path, "rb") as fh:
        data = fh.read()
    if data.startswith(BOM):
        data = data[len(BOM) :]
    if b"\x00" in data[:SNIFF_BYTES]:
        raise MeshReadError(f"{path}: not an OBJ text file (binary data in its first bytes)")
    lines = data.decode("utf-8", errors="replace").splitlines()
    kinds = [line[:2] for line in lines]
    v_at = [i for i, k in enumerate(kinds) if k in ("v ", "v\t")]
    f_at = [i for i, k in enumerate(kinds) if k in ("f ", "f\t")]
    notes = []
    other = sum(1 for k in kinds if k in ("l ", "l\t", "p ", "p\t"))
    if other:
        notes.append(f"ignored {other} line and point elements (l, p): only triangles are mapped")
    V = _vertices(path, lines, v_at)
    F = _faces(path, lines, f_at, v_at)
    return V, F, notes


def _vertices(path, lines, at) -> np.ndarray:
    if not at:
        return np.zeros((0, 3))
    body = [lines[i][2:].split("#", 1)[0] for i in at]
    try:
        flat = np.array(" ".join(body).split(), dtype=float)
        if flat.size == 3 * len(body):
            return flat.reshape(-1, 3)
    except ValueError:
        pass
    V = np.empty((len(at), 3))
    for k, (i, b) in enumerate(zip(at, body, strict=True)):  # weights, colours or a bad number: line by line
        parts = b.split()[:3]
        try:
            if len(parts) < 3:
                raise ValueError(f"{len(parts)} numbers, not 3")
            V[k] = [float(x) for x in parts]
        except ValueError as exc:
            raise MeshReadError(f"{path}: line {i + 1}: vertex {lines[i].strip()[:60]!r}: {exc}") from None
    return V


def _faces(path, lines, at, v_at) -> np.ndarray:
    if not at:
        return np.zeros((0, 3), dtype=np.int64)
    body = [lines[i][2:].split("#", 1)[0] for i in at]
    tokens = " ".join(body).split()
    if len(tokens) != 3 * len(body):
        counts = [len(b.split()) for b in body]
        bad = [k for k, c in enumerate(counts) if c != 3]
        sizes = sorted({counts[k] for k in bad})
        raise NotTriangleMeshError(
            f"{path}: {len(bad)} faces with {', '.join(map(str, sizes))} corners besides triangles (first at "
            f"line {at[bad[0]] + 1}); conformap maps triangle meshes (triangulate first)"
        )
    if any("/" in t for t in tokens):
        tokens = [t.split("/", 1)[0] for t in tokens]
    try:
        idx = np.array(tokens, dtype=np.int64).reshape(-1, 3)
    except (ValueError, OverflowError):
        for i, b in zip(at, body, strict=True):  # name the first bad corner
            for t in b.split():
                try:
                    ok = -(2**63) < int(t.split("/", 1)[0]) < 2**63
                except ValueError:
                    ok = False
                if not ok:
                    raise MeshReadError(
                        f"{path}: line {i + 1}: face corner {t!r} is not a vertex index (an integer of at most 64 bits)"
                    ) from None
        raise MeshReadError(f"{path}: unreadable face indices") from None
    if np.any(idx == 0):
        k = int(np.flatnonzero(np.any(idx == 0, axis=1))[0])
        raise MeshReadError(f"{path}: line {at[k] + 1}: OBJ index 0 (OBJ indices are 1-based, or negative)")
    F = idx - 1
    neg = idx < 0
    if neg.any():
        # relative: -1 is the last vertex read before this face's line
        before = np.searchsorted(np.asarray(v_at), np.asarray(at))
        F = np.where(neg, before[:, None] + idx, F)
    return F


def obj_bytes(V: np.ndarray, F: np.ndarray) -> bytes:
    """An OBJ file's bytes: ``v`` lines with each coordinate's shortest exact decimal (it reads back
    bit for bit), then 1-based ``f`` lines. No timestamp: the same mesh gives the same bytes.

    (meshio's writer took twice as long on a 151k-vertex brain, 1.04 s against 0.55, and stamps
    every file with the time.)

    Examples
    --------
    >>> import numpy as np
    >>> obj_bytes(np.array([[0.1, 0, 1e-20], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])).decode().splitlines()
    ['v 0.1 0.0 1e-20', 'v 1.0 0.0 0.0', 'v 0.0 1.0 0.0', 'f 1 2 3']
    """
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, dtype=np.float64).tolist()]
    lines += [f"f {a} {b} {c}" for a, b, c in (np.asarray(F, dtype=np.int64) + 1).tolist()]
    return ("\n".join(lines) + "\n").encode()
