"""Reading Wavefront OBJ triangle meshes: vertices in file order, every valid OBJ spelling accepted.

meshio's reader (used before) lost the first vertex after a UTF-8 byte-order mark, rejected valid
files (relative indices ``f -4 -2 -3``, ``v x y z w``, ``v x y z r g b``) and raised a bare
OverflowError on a huge index. Here: the mark is skipped; the first three numbers of a ``v`` line
are its position (weights and colours ignored); ``f`` corners are ``v``, ``v/vt``, ``v//vn`` or
``v/vt/vn``, 1-based or negative (relative to the vertices read so far); texture coordinates,
normals, groups, materials and smoothing lines are ignored, as are ``l`` and ``p`` elements (said
in the notes). Whole-file parsing where every ``v`` and ``f`` line is plain (the usual case: the
lines told apart by their first two bytes and the numbers parsed, all in numpy), a line by line
pass otherwise; any problem is a :class:`~conformap.MeshReadError` naming the line.
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from conformap._exceptions import MeshReadError, NotTriangleMeshError
from conformap._optional import installed

__all__ = ["read_obj", "obj_bytes"]

BOM = b"\xef\xbb\xbf"
#: Bytes at the start of a file checked for NUL bytes (a binary file, not OBJ text).
SNIFF_BYTES = 4096
#: UTF-8 line breaks that ``str.splitlines`` (the line by line reader) knows besides the control
#: bytes: where one occurs, the whole-file reader would see other lines, so the file is read line by line.
_UNICODE_BREAKS = (b"\xc2\x85", b"\xe2\x80\xa8", b"\xe2\x80\xa9")
_TAB, _LF, _CR, _SPACE = 9, 10, 13, 32  # (bytes)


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
    plain = _read_plain(data)
    if plain is not None:
        return plain
    lines = data.decode("utf-8", errors="replace").splitlines()
    kinds = [line[:2] for line in lines]
    v_at = [i for i, k in enumerate(kinds) if k in ("v ", "v\t")]
    f_at = [i for i, k in enumerate(kinds) if k in ("f ", "f\t")]
    other = sum(1 for k in kinds if k in ("l ", "l\t", "p ", "p\t"))
    V = _vertices(path, lines, v_at)
    F = _faces(path, lines, f_at, v_at)
    return V, F, _notes(other)


def _notes(other: int) -> list[str]:
    return [f"ignored {other} line and point elements (l, p): only triangles are mapped"] if other else []


def _read_plain(data: bytes) -> tuple[np.ndarray, np.ndarray, list[str]] | None:
    """:func:`read_obj`'s result for a file whose ``v`` lines are three numbers and whose ``f`` lines
    are three positive indices (``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``), parsed whole in numpy
    (the lines classified by their first two bytes, each kind's lines gathered and parsed in C);
    None for any other file, which the line by line reader
    reads (and names its problems). The same arrays either way (tested).
    """
    text = np.frombuffer(data, dtype=np.uint8)
    low = np.flatnonzero(text < _SPACE)  # (line breaks and tabs, and nothing else in a plain file)
    kind = text[low]
    if not ((kind == _LF) | (kind == _TAB) | (kind == _CR)).all():
        return None  # (other line breaks than \n and \r\n for str.splitlines, or binary)
    if text.max(initial=0) >= 128 and any(b in data for b in _UNICODE_BREAKS):
        return None
    ends, cr = low[kind == _LF], low[kind == _CR]
    if len(cr) and (cr[-1] + 1 == len(text) or not (text[cr + 1] == _LF).all()):
        return None  # (a lone carriage return breaks a line for the line by line reader)
    starts = np.concatenate([[0], ends + 1])
    lengths = np.diff(np.concatenate([starts, [len(text) + 1]]))  # (each line with its line feed)
    lengths[-1] -= 1
    first, second = (_byte_at(text, starts + k) for k in (0, 1))
    spaced = (second == _SPACE) | (second == _TAB)
    is_v, is_f = spaced & (first == ord("v")), spaced & (first == ord("f"))
    if not is_v.any() or not is_f.any():
        return None
    other = int((spaced & ((first == ord("l")) | (first == ord("p")))).sum())
    V = _three_numbers(text, lengths, is_v, float)
    F = _three_numbers(text, lengths, is_f, np.int64)
    if V is None or F is None or F.min() < 1 or F.max() == np.iinfo(np.int64).max:
        return None  # (0, relative and too large indices: the line by line reader says or resolves them)
    return V, F - 1, _notes(other)


def _byte_at(text: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``text[at]``, 0 past its end."""
    out = np.zeros(len(at), dtype=np.uint8)
    inside = at < len(text)
    out[inside] = text[at[inside]]
    return out


def _three_numbers(text: np.ndarray, lengths: np.ndarray, lines: np.ndarray, dtype) -> np.ndarray | None:
    """The ``(k, 3)`` numbers of the ``k`` lines picked by ``lines`` (each a letter, then three words,
    the first of a face corner's ``/``-separated indices taken), or None unless every one holds three."""
    body = text[np.repeat(lines, lengths)]  # (a copy: the picked lines, one after the other)
    at = np.cumsum(lengths[lines]) - lengths[lines]
    body[at] = _SPACE  # (the letter: each line then holds its numbers alone)
    blank = body <= _SPACE  # (spaces, tabs and line breaks: nothing else below it here)
    word = ~blank
    word[1:] &= blank[:-1]  # (where a word begins)
    begins = np.flatnonzero(word)
    # Three words to a line: 3k words in all, each line's first at or after its start and its third
    # before the next line's (then no line holds more or fewer), without counting them per line.
    ends = np.append(at[1:], len(body))
    if len(begins) != 3 * len(at) or not ((begins[0::3] >= at).all() and (begins[2::3] < ends).all()):
        return None  # (weights, colours, polygons or missing numbers)
    raw = body.tobytes()
    if b"/" in raw:
        raw = re.sub(rb"/[^ \t\r\n]*", b"", raw)  # (a corner's vertex index is its first)
    x = _numbers(raw, dtype, 3 * len(at))
    return None if x is None else x.reshape(-1, 3)


def _numbers(text: bytes, dtype, count: int) -> np.ndarray | None:
    """The whitespace-separated numbers of ``text``, or None unless they are ``count`` numbers of ``dtype``."""
    if b"#" in text:  # (a comment at the end of a line: the line by line reader cuts it off)
        return None
    if dtype is float:
        x = _json_floats(text)
        if x is not None:
            return x if x.size == count else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # (numpy warns, for now, where it stops before the end)
            x = np.fromstring(text, dtype=dtype, sep=" ")
    except (ValueError, DeprecationWarning):
        return None
    return x if x.size == count else None


#: The bytes a JSON number may hold (digits, sign, point, exponent) and the blanks between them:
#: only numbers are read as JSON.
_NUMBER_TEXT = b"0123456789+-.eE \t\r\n"


def _json_floats(text: bytes) -> np.ndarray | None:
    """The whitespace-separated numbers of ``text`` parsed by orjson (the ``fast`` extra) as one JSON
    array, or None where orjson is missing or the text is not such numbers.

    orjson reads them correctly rounded, as numpy does (the same bits, tested), and faster.
    JSON's numbers are a subset of numpy's (no ``+1``, ``.5``, ``1.``,
    ``inf``): those files fall to numpy (None), as do integers written ``-0``, whose sign JSON drops.
    """
    orjson = _orjson()
    if orjson is None:
        return None
    if text.translate(None, _NUMBER_TEXT):
        return None  # (true, false, null, brackets or quotes are JSON, not numbers)
    b = np.frombuffer(text, dtype=np.uint8)
    blank = b <= _SPACE  # (spaces, tabs and line breaks)
    first = blank.copy()
    first[1:] &= ~blank[:-1]  # (the first blank of each run becomes the comma)
    keep = ~blank | first
    out = b[keep]
    out[blank[keep]] = ord(",")
    joined = out.tobytes().strip(b",")
    if b",-0," in joined or joined.startswith(b"-0,") or joined.endswith(b",-0") or joined == b"-0":
        return None
    try:
        return np.array(orjson.loads(b"[" + joined + b"]"), dtype=float)
    except (orjson.JSONDecodeError, TypeError, ValueError, OverflowError):
        return None


def _vertices(path, lines, at) -> np.ndarray:
    if not at:
        return np.zeros((0, 3))
    body = [lines[i][2:].split("#", 1)[0] for i in at]
    if all(len(b.split()) == 3 for b in body):  # (a 2- and a 4-number line must not pass as two of 3)
        try:
            return np.array(" ".join(body).split(), dtype=float).reshape(-1, 3)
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
    counts = [len(b.split()) for b in body]
    if any(c != 3 for c in counts):  # (each face on its own: a 2- and a 4-corner face are no two triangles)
        bad = [k for k, c in enumerate(counts) if c != 3]
        sizes = sorted({counts[k] for k in bad})
        raise NotTriangleMeshError(
            f"{path}: {len(bad)} faces with {', '.join(map(str, sizes))} corners besides triangles (first at "
            f"line {at[bad[0]] + 1}); conformap maps triangle meshes (triangulate first)"
        )
    tokens = " ".join(body).split()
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

    The numbers are Python's ``repr`` of each coordinate; with orjson installed (the ``fast``
    extra) it spells them, the same bytes several times faster.

    (meshio's writer took twice as long on a 151k-vertex brain, 1.04 s against 0.55, and stamps
    every file with the time.)

    Examples
    --------
    >>> import numpy as np
    >>> obj_bytes(np.array([[0.1, 0, 1e-20], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])).decode().splitlines()
    ['v 0.1 0.0 1e-20', 'v 1.0 0.0 0.0', 'v 0.0 1.0 0.0', 'f 1 2 3']
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64) + 1
    return _lines(V, b"v") + _lines(F, b"f")


def textured_obj_bytes(V: np.ndarray, UV: np.ndarray, F: np.ndarray, mtl: str, material: str) -> bytes:
    """A textured OBJ file's bytes, one texture coordinate per vertex: ``mtllib mtl``, the ``v`` lines
    and ``vt`` lines (each number's shortest exact decimal, as :func:`obj_bytes`), ``usemtl material``
    and ``f a/a b/b c/c`` lines.

    Examples
    --------
    >>> import numpy as np
    >>> V, UV = np.eye(3), np.array([[0.0, 0], [1, 0], [0, 0.5]])
    >>> textured_obj_bytes(V, UV, np.array([[0, 1, 2]]), "m.mtl", "tex").decode().splitlines()[-3:]
    ['vt 0.0 0.5', 'usemtl tex', 'f 1/1 2/2 3/3']
    """
    V, UV = (np.ascontiguousarray(X, dtype=np.float64) for X in (V, UV))
    F = np.ascontiguousarray(F, dtype=np.int64) + 1
    faces = ("f %d/%d %d/%d %d/%d\n" * len(F)) % tuple(np.repeat(F, 2, axis=1).ravel().tolist())
    return b"".join(
        [
            f"mtllib {mtl}\n".encode(),
            _lines(V, b"v"),
            _lines(UV, b"vt"),
            f"usemtl {material}\n".encode(),
            faces.encode(),
        ]
    )


def _lines(X: np.ndarray, key: bytes) -> bytes:
    """``key a b ...`` lines of the rows of a float64 or int64 (k, c) array, floats as their shortest
    exact decimal: orjson's spelling where it is installed, else one %-format of the whole block
    (rather than an f-string a line)."""
    if not len(X):
        return b""
    orjson = _orjson()
    if orjson is not None:
        return b"".join([key, b" ", _orjson_rows(orjson, X, key), b"\n"])
    line = key.decode() + (" %r" if X.dtype.kind == "f" else " %d") * X.shape[1] + "\n"
    return ((line * len(X)) % tuple(X.ravel().tolist())).encode()


#: The smallest magnitude from which orjson spells a finite float as ``repr`` does (checked with orjson
#: 3.9 to 3.13, and tested): below it Python writes ``1e-05`` where orjson writes ``0.00001``.
REPR_ALIKE_FROM = 1e-4


def _orjson():
    """orjson, or None when it is not installed."""
    return installed("orjson")


def _orjson_rows(orjson, X: np.ndarray, key: bytes) -> bytes:
    """The rows of ``X`` (k, 3), float64 or int64, as ``a b c`` lines joined by ``\\n{key} ``: orjson's
    JSON of the array (``[[a,b,c],[...]]``) with its brackets and commas turned to OBJ's spaces and
    line breaks. Floats below :data:`REPR_ALIKE_FROM` (but 0) and NaN or infinities are spelled by ``repr``."""
    Y, odd = _repr_alike(X)
    text = orjson.dumps(Y, option=orjson.OPT_SERIALIZE_NUMPY)[2:-2]
    text = text.replace(b"],[", b"\n" + key + b" ").replace(b",", b" ")
    if odd is None:
        return text
    parts = text.split(b"null")  # (orjson writes NaN as null, which no number contains)
    spelled = [repr(v).encode() for v in X[odd].tolist()]  # (row by row, as the nulls come)
    return b"".join([parts[0], *(s + p for s, p in zip(spelled, parts[1:], strict=True))])


def _repr_alike(X: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """``X`` with the floats orjson spells otherwise than ``repr`` set to NaN, and where they are (None: nowhere)."""
    if X.dtype.kind != "f":
        return X, None
    a = np.abs(X)
    odd = ~(((a >= REPR_ALIKE_FROM) & (a < np.inf)) | (X == 0))
    return (np.where(odd, np.nan, X), odd) if odd.any() else (X, None)
