"""Property-based robustness: corrupted files and random arrays give documented errors, never a crash.

Every run of ``check`` and ``map`` on a mutated mesh file must end with exit 0, 1 (``check``: readable
but invalid) or 2 (unusable input), with one line on stderr when it fails and nothing left behind; the
Python API raises only :class:`conformap.ConformapError` subclasses. The quick suite tries a few hundred
cases; ``-m slow`` tries thousands.
"""

import functools
import itertools
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis", reason="property-based tests need hypothesis (the test extra)")
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from _common import within  # noqa: E402
from conformap import ConformapError, gallery, sphere_map, validate, write_mesh  # noqa: E402
from conformap.cli import main  # noqa: E402
from conformap.mesh.repair import repair_mesh  # noqa: E402

#: What a repaired mesh may still be (repair does not close holes, join pieces or cut handles).
REPAIR_LEAVES = {"NotClosedError", "DisconnectedError", "GenusError", "OrientationError", "NonFiniteCoordinatesError"}

FORMATS = (".obj", ".ply", ".off", ".stl")
QUICK = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
#: CI's long runs draw the same examples every time (a seed from each test's own code): its time
#: and any failure repeat from run to run.
LONG = settings(
    max_examples=3000, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@functools.cache
def _originals() -> dict[str, bytes]:
    """A small valid mesh in every format, as bytes (made once)."""
    V, F = gallery.icosphere(1)
    with tempfile.TemporaryDirectory() as folder:
        return {s: write_mesh(Path(folder) / f"m{s}", V, F).read_bytes() for s in FORMATS}


_CASES = itertools.count()


def _mutate(data: bytes, cut: float, flips: list[tuple[float, int]], junk: bytes) -> bytes:
    out = bytearray(data[: int(cut * len(data))] if cut < 1 else data)
    for where, value in flips:
        if out:
            out[int(where * (len(out) - 1))] = value
    return bytes(out) + junk


#: Seconds a command may take on a case before it counts as hung (meshio's PLY and OFF readers
#: looped forever on a header cut short).
HANG_SECONDS = 30


def _run(argv, capsys):
    with within(HANG_SECONDS), warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # numpy's warnings must not reach stderr either
        code = main(argv)
    return code, capsys.readouterr().err


mutations = st.tuples(
    st.sampled_from(FORMATS),
    st.floats(0.0, 1.2),
    st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=6),
    st.binary(max_size=40),
)


def _check_file_case(case, tmp_path, capsys):
    suffix, cut, flips, junk = case
    folder = tmp_path / f"case{next(_CASES)}"
    folder.mkdir()
    path = folder / f"in{suffix}"
    path.write_bytes(_mutate(_originals()[suffix], cut, flips, junk))
    code, err = _run(["check", str(path)], capsys)
    assert code in (0, 1, 2), err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("conformap check: error:"), err
    out = folder / "out.obj"
    code, err = _run(["map", str(path), "-o", str(out), "--quality", "fast", "-q"], capsys)
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("conformap map: error:"), err
        assert sorted(p.name for p in folder.iterdir()) == [path.name]  # no output, no temporary
    else:
        assert out.exists()
    # repair, and a map with every option that makes a map possible: documented outcomes only
    fixed = folder / "fixed.obj"
    code, err = _run(["repair", str(path), "-o", str(fixed), "-q"], capsys)
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("conformap repair: error:"), err
        assert not fixed.exists()
    saved = folder / "saved.obj"
    argv = ["map", str(path), "-o", str(saved), "--repair", "--fill-holes", "--component", "largest", "-q"]
    code, err = _run([*argv, "--quality", "fast"], capsys)
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and not saved.exists(), err


@QUICK
@given(case=mutations)
@example(case=(".stl", 1.0, [(0.09154330116368882, 77)], b""))  # (a 2e8 coordinate: collapsed disk-map triangles)
@pytest.mark.needs("meshio")
def test_corrupted_files_give_documented_errors(case, tmp_path, capsys):
    _check_file_case(case, tmp_path, capsys)


@pytest.mark.slow
@LONG
@given(case=mutations)
def test_corrupted_files_give_documented_errors_long(case, tmp_path, capsys):
    _check_file_case(case, tmp_path, capsys)


coordinates = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.sampled_from([0.0, 1e-310, 1e308, -1e308])
arrays = st.tuples(
    st.integers(0, 14).flatmap(
        lambda n: st.lists(st.tuples(coordinates, coordinates, coordinates), min_size=n, max_size=n)
    ),
    st.lists(st.tuples(st.integers(-2, 16), st.integers(-2, 16), st.integers(-2, 16)), max_size=30),
)


def _check_array_case(case):
    V, F = case
    V = np.array(V, dtype=float).reshape(-1, 3)
    F = np.array(F, dtype=np.int64).reshape(-1, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            W, G, vmap, _ = repair_mesh(V, F)  # what it cannot use, it drops
        except ConformapError:
            W = None  # (arrays that are no triangle mesh at all: a documented error)
        assert (
            W is None
            or np.array_equal(W, V[vmap], equal_nan=True)
            and (G.size == 0 or (G.min() >= 0 and G.max() < len(W)))
        )
        if W is not None and G.size:
            assert validate(W, G).problems[:1] == [] or validate(W, G).problems[0].error.__name__ in REPAIR_LEAVES
        rep = validate(V, F)
        try:
            m = sphere_map(V, F, quality="fast")
        except ConformapError:
            return  # (a documented error; a valid report may still fail the solve, naming why)
    assert rep.valid
    d = m.distortion()
    assert d["flipped"] == 0 and abs(d["degree"] - 1.0) < 1e-6


@QUICK
@given(case=arrays)
def test_random_arrays_give_documented_errors(case):
    _check_array_case(case)


@pytest.mark.slow
@LONG
@given(case=arrays)
def test_random_arrays_give_documented_errors_long(case):
    _check_array_case(case)


@QUICK
@given(case=st.tuples(st.sampled_from([gallery.octahedron, gallery.icosahedron]), st.data()))
def test_valid_meshes_with_random_damage_map_or_say_why(case):
    make, data = case
    V, F = make()
    V = V.copy()
    F = F.copy()
    k = data.draw(st.integers(0, len(F) - 1))
    what = data.draw(st.sampled_from(["drop", "dup", "flip", "move", "nan"]))
    if what == "drop":
        F = np.delete(F, k, axis=0)
    elif what == "dup":
        F = np.vstack([F, F[k]])
    elif what == "flip":
        F[k] = F[k][::-1]
    elif what == "move":
        V[F[k, 0]] = V[F[k, 1]]
    else:
        V[F[k, 2], 1] = np.nan
    _check_array_case((V.tolist(), F.tolist()))


_PLAIN_NUMBER = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(repr),
    st.floats(-1e6, 1e6).map(lambda x: f"{x:.6g}"),
    st.floats(-1e6, 1e6).map(lambda x: f"{x:.3e}"),
    st.integers(-100, 100).map(str),
)
_ODD_NUMBER = st.sampled_from(
    ["nan", "inf", "-inf", "-0", "1e400", "+.5", "5.", ".5e-3", "INF", "1_0", "x", "0x10", "١"]
)
_BLANK = st.sampled_from([" ", "\t", "  ", " \t"])


#: What turns a plain OBJ text into one the whole-file reader must leave to the line by line reader.
_OBJ_FLAWS = (
    "odd number", "weight", "split", "polygon", "bad corner", "comment", "lone cr", "split corners",
)  # fmt: skip


@st.composite
def _obj_texts(draw) -> str:
    """OBJ texts, half of them plain (the whole-file reader's), the rest with one flaw of
    :data:`_OBJ_FLAWS` (an odd number, a weight, a vertex's numbers split 2 + 4 over two lines,
    a polygon, a 0 / relative / too large / non-integer index, a comment after numbers, a lone
    carriage return, a face's corners split 2 + 4); other elements, CRLF or LF, a final line feed
    or not, either way."""
    n = draw(st.integers(3, 6))
    vertices = [[draw(_PLAIN_NUMBER) for _ in range(3)] for _ in range(n)]
    corner = st.integers(1, n).map(str)
    faces = [[draw(corner) for _ in range(3)] for _ in range(draw(st.integers(3, 6)))]
    flaw = draw(st.sampled_from((None,) * len(_OBJ_FLAWS) + _OBJ_FLAWS))
    k = draw(st.integers(0, 1))  # (which line the flaw is on)
    if flaw == "odd number":
        vertices[k][draw(st.integers(0, 2))] = draw(_ODD_NUMBER)
    elif flaw == "weight":
        vertices[k].append("1")
    elif flaw == "split":
        vertices[k + 1].insert(0, vertices[k].pop())
    elif flaw == "polygon":
        faces[k].append("1")
    elif flaw == "bad corner":
        faces[k][draw(st.integers(0, 2))] = draw(
            st.sampled_from(["0", "-1", str(n + 1), "3.0", "99999999999999999999"])
        )
    elif flaw == "comment":
        vertices[k].append("# c")
    elif flaw == "split corners":
        faces[k + 1].insert(0, faces[k].pop())
    spelling = st.sampled_from(["{}", "{}/1", "{}//2", "{}/1/2"])
    lines = ["v" + "".join(draw(_BLANK) + x for x in v) for v in vertices]
    lines += ["f" + "".join(draw(_BLANK) + draw(spelling).format(c) for c in f) for f in faces]
    extras = st.sampled_from(["# c", "vt 0 0", "vn 0 0 1", "g a", "l 1 2", "p 1", "", "s off"])
    for _ in range(draw(st.integers(0, 3))):
        lines.insert(draw(st.integers(0, len(lines))), draw(extras))
    end = draw(st.sampled_from(["\n", "\r\n"]))
    text = end.join(lines) + draw(st.sampled_from([end, ""]))
    return text.replace(end, "\r", 1) if flaw == "lone cr" else text


def _read_both_ways(text: str):
    """What read_obj gives for ``text`` (the arrays, or the error's name and message), and what the line
    by line reader alone gives."""
    from unittest import mock

    import conformap.io.obj as obj

    def read(p):
        try:
            return obj.read_obj(p)
        except ConformapError as exc:
            return type(exc).__name__, str(exc)

    with tempfile.TemporaryDirectory() as folder:
        p = Path(folder) / "m.obj"
        p.write_bytes(text.encode())
        either = read(p)
        with mock.patch.object(obj, "_read_plain", lambda data: None):
            return either, read(p)


@QUICK
@given(text=_obj_texts())
def test_whole_file_obj_reader_agrees_with_the_line_by_line_reader(text):
    _check_obj_readers_agree(text)


@pytest.mark.slow
@LONG
@given(text=_obj_texts())
def test_whole_file_obj_reader_agrees_with_the_line_by_line_reader_long(text):
    _check_obj_readers_agree(text)


def _check_obj_readers_agree(text: str) -> None:
    fast, slow = _read_both_ways(text)
    if isinstance(slow[0], str):  # the line by line reader's error: the whole-file reader must not have read it
        assert fast == slow
        return
    assert not isinstance(fast[0], str), fast
    assert np.array_equal(fast[0], slow[0], equal_nan=True) and fast[0].dtype == slow[0].dtype
    assert np.array_equal(fast[1], slow[1]) and fast[1].dtype == slow[1].dtype and fast[2] == slow[2]


#: Numbers a user may type: the edges of every range, and what no range takes.
_numbers = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "0", "-0", "1e-320", "1e308", "-1", "1", "2", "3", "100000", "1e9", "0.5"]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-(10**6), 10**6).map(str),
)

#: (command, option, how many numbers it takes, whether the run reads the real mesh).
_NUMERIC_OPTIONS = [
    ("map", "--radius", 1, True),
    ("map", "--puncture", 1, True),
    ("map", "--north", 1, True),
    ("map", "--refine-iterations", 1, True),
    ("map", "--fill-holes", 1, True),
    ("map", "--remove-handles", 1, True),
    ("map", "--north-point", 3, True),
    ("texture", "--uv-scale", 1, True),
    ("texture", "--uv-rotate", 1, True),
    ("texture", "--uv-shift", 2, True),
    ("render", "--size", 2, False),
    ("render", "--view", 1, False),
    ("flatten", "--size", 2, False),
    ("flatten", "--turn-north", 1, False),
    ("gallery", "--size", 2, False),
    ("demo", "--subdivisions", 1, False),
    ("batch", "--workers", 1, False),
]


@QUICK
@given(case=st.tuples(st.sampled_from(_NUMERIC_OPTIONS), st.lists(_numbers, min_size=3, max_size=3)))
@pytest.mark.needs("PIL")
def test_numeric_options_are_checked_with_one_line(case, tmp_path, capsys):
    # any value of any numeric option: a map, or exit 2 with one line; never a traceback
    (command, option, count, real), numbers = case
    values = numbers[:count]
    if option == "--view":
        values = [f"{numbers[0]},{numbers[1]}"]
    folder = tmp_path / f"case{next(_CASES)}"
    folder.mkdir()
    mesh = write_mesh(folder / "m.obj", *gallery.icosphere(1)) if real else folder / "missing.obj"
    blocked = folder / "a_file"  # (where a folder is wanted: commands that would render stop there)
    blocked.write_text("")
    out = {"map": "s.obj", "texture": "t.obj", "render": "r.png", "flatten": "f.png"}.get(command)
    argv = {
        "gallery": ["gallery", "-o", str(blocked)],
        "demo": ["demo", "-o", str(blocked)],
        "batch": ["batch", str(mesh), "-o", str(blocked)],
    }.get(command, [command, str(mesh), "-o", str(folder / (out or "x")), "--quality", "fast", "-q"])
    given = [f"{option}={values[0]}"] if count == 1 else [option, *values]  # (argparse reads -inf as a flag)
    code, err = _run([*argv, *given], capsys)
    assert code in (0, 2), err
    if code == 2:  # (a usage error the top parser finds, such as a value read as a flag, names no command)
        assert err.count("\n") == 1 and err.startswith("conformap") and ": error: " in err, err


#: Arrays of any shape and kind: what a caller might pass where (n, 3) vertices and (m, 3) faces go.
_any_arrays = st.tuples(
    st.sampled_from([np.float64, np.float32, np.int64, np.bool_, np.complex128]),
    st.lists(st.integers(0, 5), min_size=1, max_size=3),
    st.sampled_from([np.int64, np.int32, np.float64, np.uint8]),
    st.lists(st.integers(0, 5), min_size=1, max_size=3),
    st.integers(0, 2**31 - 1),
)


def _arrays_of(case):
    vdtype, vshape, fdtype, fshape, seed = case
    rng = np.random.default_rng(seed)
    V = (rng.standard_normal(vshape) * 3).astype(vdtype)
    F = rng.integers(-1, 8, fshape).astype(fdtype)
    return V, F


@QUICK
@given(case=_any_arrays)
def test_the_api_takes_any_arrays_with_its_own_errors(case, tmp_path_factory):
    import conformap

    V, F = _arrays_of(case)
    out = tmp_path_factory.mktemp("w") / "m.obj"
    calls = [
        lambda: conformap.validate(V, F),
        lambda: conformap.cotangent_laplacian(V, F),
        lambda: repair_mesh(V, F),
        lambda: conformap.sphere_map(V, F, quality="fast"),
        lambda: conformap.disk_map(V, F),
        lambda: write_mesh(out, V, F),
    ]
    for call in calls:
        try:
            call()
        except ConformapError:
            pass  # (documented; any other exception fails the test)
