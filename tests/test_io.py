import os

import numpy as np
import pytest

import conformap.io as cio
from _common import DATA, within
from conformap import MeshReadError, MeshWriteError, NotTriangleMeshError, gallery, read_mesh, sphere_map, write_mesh
from conformap._optional import installed
from conformap.cli import main


@pytest.fixture
def mesh():
    V, F = gallery.bumpy_sphere(2)
    perm = np.random.default_rng(1).permutation(len(V))  # vertex order with no pattern to it
    return V[perm], np.argsort(perm)[F]


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".off"])
@pytest.mark.needs("meshio")
def test_round_trip_keeps_order_and_values(tmp_path, mesh, suffix):
    V, F = mesh
    V0, F0 = V.copy(), F.copy()
    p = write_mesh(tmp_path / f"m{suffix}", V, F)
    back = read_mesh(p)
    np.testing.assert_array_equal(back.V, V)  # text formats use repr, binary PLY doubles: exact
    np.testing.assert_array_equal(back.F, F)
    assert back.vertex_map is None and back.notes == []
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)


@pytest.mark.needs("meshio")
def test_stl_merges_corners_and_returns_the_map(tmp_path, mesh):
    V, F = mesh
    p = write_mesh(tmp_path / "m.stl", V, F)
    back = read_mesh(p)
    assert len(back.V) == len(V) and len(back.F) == len(F)
    assert back.vertex_map.shape == (3 * len(F),)
    # vertices are numbered by first appearance among the stored corners
    first = back.vertex_map[np.sort(np.unique(back.vertex_map, return_index=True)[1])]
    np.testing.assert_array_equal(first, np.arange(len(back.V)))
    # each stored corner sits where its original vertex was (STL is float32 here)
    np.testing.assert_allclose(back.V[back.vertex_map], V[F.ravel()], atol=1e-6)
    assert "merged" in back.notes[0]


@pytest.mark.needs("meshio")
def test_ply_keeps_per_vertex_data(tmp_path, mesh):
    V, F = mesh
    lon = np.linspace(-1, 1, len(V))
    write_mesh(tmp_path / "m.ply", V, F, point_data={"lon": lon})
    import meshio

    np.testing.assert_array_equal(meshio.read(tmp_path / "m.ply").point_data["lon"], lon)


def test_outputs_open_in_trimesh(tmp_path, mesh):
    trimesh = pytest.importorskip("trimesh")
    V, F = mesh
    for suffix in (".obj", ".ply", ".off", ".stl"):
        p = write_mesh(tmp_path / f"m{suffix}", V, F)
        t = trimesh.load(p, process=False, force="mesh")
        assert len(t.faces) == len(F)
        if suffix != ".stl":
            np.testing.assert_allclose(t.vertices, V, atol=1e-12)


def test_reads_the_shipped_spot():
    mf = read_mesh(DATA / "spot.obj")
    assert mf.V.shape == (2930, 3) and mf.F.shape == (5856, 3) and mf.format == "obj"


@pytest.mark.needs("meshio")
def test_read_errors(tmp_path):
    with pytest.raises(MeshReadError, match="no such file"):
        read_mesh(tmp_path / "missing.obj")
    (tmp_path / "a.xyz").write_text("1 2 3\n")  # (an unknown suffix is looked into: FreeSurfer has none)
    with pytest.raises(MeshReadError, match="unknown mesh format '.xyz'.*GIFTI .* FreeSurfer"):
        read_mesh(tmp_path / "a.xyz")
    (tmp_path / "folder.obj").mkdir()
    with pytest.raises(MeshReadError, match="not a regular file"):
        read_mesh(tmp_path / "folder.obj")
    bad = tmp_path / "bad.off"
    bad.write_text("this is not an OFF file\n")
    with pytest.raises(MeshReadError, match="cannot read as OFF"):
        read_mesh(bad)
    binary = tmp_path / "bad.ply"
    binary.write_bytes(os.urandom(200))
    with pytest.raises(MeshReadError, match="cannot read as PLY"):
        read_mesh(binary)


@pytest.mark.needs("meshio")
def test_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path, mesh, monkeypatch):
    V, F = mesh
    import meshio

    def half_write(path, m, **kw):
        with open(path, "w") as fh:
            fh.write("ply\n")  # a partial file ...
        raise OSError("disk full")  # ... then the failure

    monkeypatch.setattr(meshio.ply, "write", half_write)
    target = tmp_path / "out.ply"
    target.write_text("precious\n")
    with pytest.raises(MeshWriteError, match="disk full"):
        write_mesh(target, V, F)
    assert target.read_text() == "precious\n"
    assert sorted(os.listdir(tmp_path)) == ["out.ply"]
    # conformap's own OBJ writer: the same, through write_bytes
    import conformap.io.obj

    def fails(V, F):
        raise OSError("disk full")

    monkeypatch.setattr(conformap.io.obj, "obj_bytes", fails)
    target = tmp_path / "out.obj"
    target.write_text("precious\n")
    with pytest.raises((MeshWriteError, OSError), match="disk full"):
        write_mesh(target, V, F)
    assert target.read_text() == "precious\n" and sorted(os.listdir(tmp_path)) == ["out.obj", "out.ply"]


def test_write_errors(tmp_path, mesh):
    V, F = mesh
    with pytest.raises(MeshWriteError, match="unknown mesh format"):
        write_mesh(tmp_path / "out.abc", V, F)
    with pytest.raises(MeshWriteError, match="does not exist"):
        write_mesh(tmp_path / "nope" / "out.obj", V, F)


def test_written_file_has_normal_permissions(tmp_path, mesh):
    p = write_mesh(tmp_path / "m.obj", *mesh)
    assert os.stat(p).st_mode & 0o044  # readable by others (mkstemp alone would give 0600)


def test_registry_drives_format_detection():
    assert set(cio.FORMATS) == {".obj", ".ply", ".off", ".stl"}
    assert cio.format_of("A/B.OBJ") == "obj"


TETRA_FACES = "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n"


@pytest.mark.parametrize(
    "text",
    [
        "\ufeffv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n" + TETRA_FACES,  # a UTF-8 byte-order mark
        "v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nv 0 0 1 1\n" + TETRA_FACES,  # weights
        "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nv 0 0 1 1 1 1\n" + TETRA_FACES,  # colours
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf -4 -2 -3\nf -4 -3 -1\nf -3 -2 -1\nf -4 -1 -2\n",  # relative
        "# c\nv 0 0 0\nv 1 0 0\nvt 0 0\nv 0 1 0\nv 0 0 1  # tip\nvn 0 0 1\ng a\nusemtl m\ns off\n"
        "f 1/1 3/1 2/1\nf 1//1 2//1 4//1\nf 2/1/1 3/1/1 4/1/1\nf 1 4 3 # last\nl 1 2\n",  # all spellings
    ],
    ids=["bom", "weights", "colours", "relative", "spellings"],
)
def test_every_valid_obj_spelling_reads_the_same_tetrahedron(text, tmp_path):
    p = tmp_path / "t.obj"
    p.write_bytes(text.encode("utf-8"))
    mf = read_mesh(p)
    np.testing.assert_array_equal(mf.V, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    np.testing.assert_array_equal(mf.F, [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])


def _plain_obj_spellings():
    """OBJ texts the whole-file reader takes, each spelt differently (line ends, tabs, numbers, extras)."""
    rng = np.random.default_rng(5)
    V = rng.standard_normal((40, 3)) * 10.0 ** rng.integers(-12, 12, (40, 1))
    F = rng.integers(1, 41, (70, 3))
    exact = "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in V.tolist())
    short = "".join(f"v\t{x:.6g}\t{y:.6e}  {z:.9f}\n" for x, y, z in V.tolist())
    faces = "".join(f"f {a} {b} {c}\n" for a, b, c in F.tolist())
    slashed = "".join(f"f {a}/{a} {b}//{b}\t{c}/1/{c}\n" for a, b, c in F.tolist())
    extras = "# made by hand\nmtllib m.mtl\n\n" + exact.replace("\nv", "\nvt 0.5 0.5\nvn 0 0 1\nv", 5)
    return {
        "exact": exact + faces,
        "short-tabs": short + slashed,
        "crlf": (exact + faces).replace("\n", "\r\n"),
        "no-final-newline": exact + faces.rstrip("\n"),
        "extras-interleaved": extras + "g a\nusemtl m\n" + faces.replace("\nf", "\nl 1 2\np 3\nf", 1),
    }


@pytest.mark.parametrize("name", list(_plain_obj_spellings()))
def test_whole_file_obj_reader_gives_the_line_by_line_readers_arrays(name, tmp_path, monkeypatch):
    import conformap.io.obj as obj

    p = tmp_path / "m.obj"
    p.write_bytes(_plain_obj_spellings()[name].encode())
    assert obj._read_plain(p.read_bytes()) is not None  # (these take the whole-file path)
    V, F, notes = obj.read_obj(p)
    monkeypatch.setattr(obj, "_read_plain", lambda data: None)
    V2, F2, notes2 = obj.read_obj(p)
    assert V.dtype == V2.dtype and F.dtype == F2.dtype and V.shape == (40, 3) and F.shape == (70, 3)
    assert np.array_equal(V, V2) and np.array_equal(F, F2) and notes == notes2  # (bit for bit)


def test_whole_file_obj_reader_reads_floats_through_orjson_as_numpy_does(tmp_path, monkeypatch):
    # orjson (the fast extra) parses the vertex block as one JSON array: the same bits as numpy's
    # parse for every spelling (shortest, fixed, long exponents, subnormals, integers, signed zeros),
    # and the spellings JSON lacks (+1, .5, 1., inf, an integer -0) fall to numpy
    import conformap.io.obj as obj

    if obj._orjson() is None:
        pytest.skip("orjson (the fast extra) is not installed")
    rng = np.random.default_rng(3)
    x = rng.normal(size=600) * 10.0 ** rng.integers(-300, 300, size=600)
    words = [repr(float(v)) for v in x[:150]] + [f"{v:.9g}" for v in x[150:300]] + [f"{v:.20e}" for v in x[300:450]]
    words += [repr(float(v)) for v in rng.random(60) * 1e-310] + [str(int(v)) for v in rng.integers(-9, 9, 84)]
    words += ["-0.0", "0.0", "1E+5", "-2.5e-3", "7"]
    for extra, by_json in [([], True), (["-0"], False), ([".5"], False), (["+1"], False), (["1."], False),
                           (["1e400"], False)]:  # fmt: skip
        ws = words + extra + ["1"] * (-(len(words) + len(extra)) % 3)
        assert (obj._json_floats(" ".join(ws).encode()) is not None) == by_json, extra
        p = tmp_path / "m.obj"
        p.write_text("".join(f"v {a}  {b}\t{c}\n" for a, b, c in zip(*[iter(ws)] * 3, strict=True)) + "f 1 2 3\n")
        V = obj.read_obj(p)[0]
        with monkeypatch.context() as m:
            m.setattr(obj, "_orjson", lambda: None)
            V2 = obj.read_obj(p)[0]
        assert np.array_equal(V.view(np.int64), V2.view(np.int64)), extra  # (bit for bit, the sign of zero too)
        assert np.signbit(V.ravel()[words.index("-0.0")]) and not np.signbit(V.ravel()[words.index("0.0")])
    assert obj._json_floats(b"1 true 2") is None and obj._json_floats(b"1 [2] 3") is None


@pytest.mark.parametrize(
    "text",
    [
        "v 0 0\nv 1 0 0 1\nv 0 1 0\nf 1 2 3\n",  # 6 numbers for 2 vertices, wrongly split
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2\nf 3 4 1 2\n",  # 6 corners for 2 faces
        "v 0 0 0 1\nv 1 0\nv 0 1 0\nf 1 2 3\n",  # 6 numbers for 2 vertices, the other way round
        "v 0 0 0\nv \nv 1 0 0 0 1 0\nf 1 2 3\n",  # 9 numbers for 3 vertices, none on one line
        "v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3\r",  # lone carriage returns end lines too
        "v 0 0 0\nv 1 0 0\nv 0 1 0\x0bv 0 0 1\nf 1 2 3\n",  # so does a vertical tab
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -1\n",  # relative indices
        "v 0 0 0 # a\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # a comment after a vertex
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n",  # beyond int64
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3.0\n",  # not an index
    ],
    ids=[
        "vertex-split",
        "face-split",
        "vertex-split-back",
        "empty-vertex",
        "lone-cr",
        "vertical-tab",
        "relative",
        "comment",
        "overflow",
        "float-index",
    ],
)
def test_whole_file_obj_reader_leaves_the_other_files_to_the_line_by_line_reader(text, tmp_path):
    import conformap.io.obj as obj

    assert obj._read_plain(text.encode()) is None


@pytest.mark.parametrize(
    "text, error, match",
    [
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n", MeshReadError, "line 4.*64 bits"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", MeshReadError, "line 4: OBJ index 0 .*1-based"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n", NotTriangleMeshError, "1 faces with 4 corners.*line 5"),
        ("v 0 0 zero\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", MeshReadError, "line 1: vertex"),
        ("", MeshReadError, "no vertices"),
        ("v 0 0\nv 1 0 0 1\nv 0 1 0\nf 1 2 3\n", MeshReadError, "line 1: vertex 'v 0 0': 2 numbers"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2\nf 3 4 1 2\n", NotTriangleMeshError, "2 faces with 2, 4"),
    ],
    ids=["overflow", "zero", "quad", "number", "empty", "split-vertex", "split-faces"],
)
def test_bad_obj_is_a_clear_error_naming_the_line(text, error, match, tmp_path):
    p = tmp_path / "bad.obj"
    p.write_text(text)
    with pytest.raises(error, match=match):
        read_mesh(p)


@pytest.mark.needs("meshio")
def test_binary_garbage_and_empty_files_are_read_errors_in_every_format(tmp_path):
    for suffix in (".obj", ".ply", ".off", ".stl"):
        empty = tmp_path / f"empty{suffix}"
        empty.write_bytes(b"")
        with pytest.raises(MeshReadError):
            read_mesh(empty)
    garbage = tmp_path / "garbage.obj"
    garbage.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(MeshReadError, match="binary"):
        read_mesh(garbage)


@pytest.mark.needs("meshio")
def test_quads_are_not_triangles_in_every_format(tmp_path):
    ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    ply += "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    (tmp_path / "q.ply").write_text(ply + "0 0 0\n1 0 0\n0 1 0\n1 1 0\n4 0 1 3 2\n")
    (tmp_path / "q.off").write_text("OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n4 0 1 3 2\n")
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n")
    for name in ("q.off", "q.obj", "q.ply"):
        with pytest.raises(NotTriangleMeshError):
            read_mesh(tmp_path / name)


@pytest.mark.needs("meshio")
def test_an_off_file_cut_after_its_first_line_says_so(tmp_path):
    for i, text in enumerate(("OFF\n", "OFF\n\n# a comment\n  \t\n", "OFF")):
        (tmp_path / f"{i}.off").write_text(text)
        with within(20), pytest.raises(MeshReadError, match="no counts line"):  # (meshio's reader: forever)
            read_mesh(tmp_path / f"{i}.off")
    (tmp_path / "ok.off").write_text("OFF\n# counts next\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert read_mesh(tmp_path / "ok.off").F.tolist() == [[0, 1, 2]]


@pytest.mark.needs("meshio")
def test_a_truncated_binary_stl_says_so(tmp_path, mesh):
    p = write_mesh(tmp_path / "m.stl", *mesh)
    data = p.read_bytes()
    cut = tmp_path / "cut.stl"
    cut.write_bytes(data[:-20])  # (meshio then read it as ASCII and found no vertices)
    with pytest.raises(MeshReadError, match=r"binary STL header says \d+ triangles .* truncated or corrupt"):
        read_mesh(cut)
    ascii_stl = tmp_path / "a.stl"
    facet = "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    ascii_stl.write_text(f"solid t\n{facet}endsolid t\n")
    assert read_mesh(ascii_stl).V.shape == (3, 3)


def test_a_huge_file_is_refused_at_once(tmp_path, monkeypatch):
    p = tmp_path / "huge.obj"
    with open(p, "wb") as f:
        f.truncate(3 * 2**30)  # a sparse 3 GiB file: no disk used; refused by its size, never read
    with pytest.raises(MeshReadError, match=r"3\.0 GiB, more than the 2 GiB"):
        read_mesh(p)
    monkeypatch.setenv("CONFORMAP_MAX_FILE_GB", "0.000001")
    with pytest.raises(MeshReadError, match="CONFORMAP_MAX_FILE_GB"):
        read_mesh(DATA / "spot.obj")


def test_obj_written_by_conformap_reads_back_bit_for_bit_and_is_reproducible(tmp_path, mesh):
    V, F = mesh
    V = V * np.pi + 1e-17  # (digits that a fixed-width format would round)
    a, b = write_mesh(tmp_path / "a.obj", V, F), write_mesh(tmp_path / "b.obj", V, F)
    back = read_mesh(a)
    assert np.array_equal(back.V, V) and np.array_equal(back.F, F)
    assert a.read_bytes() == b.read_bytes()  # no timestamp: the same mesh, the same file


def test_obj_writer_with_orjson_writes_the_bytes_of_the_one_without(monkeypatch):
    import conformap.io.obj as obj

    if obj._orjson() is None:
        pytest.skip("orjson is not installed (the fast extra): only the repr writer is here")
    rng = np.random.default_rng(3)
    V = rng.normal(size=(4000, 3)) * 10.0 ** rng.uniform(-12, 20, (4000, 3))  # (either side of REPR_ALIKE_FROM)
    V[:50] = rng.normal(size=(50, 3))
    V[0] = [np.nan, np.inf, -np.inf]
    V[1] = [0.0, -0.0, 1e-4]
    V[2] = [1e16, 1e-5, np.nextafter(1e-4, 0)]
    V[3] = [5e-324, 1.7976931348623157e308, 2.0**53]
    F = rng.integers(0, len(V), (3000, 3))
    fast = obj.obj_bytes(V, F)
    monkeypatch.setattr(obj, "_orjson", lambda: None)
    assert fast == obj.obj_bytes(V, F)
    assert fast.count(b"\n") == len(V) + len(F) and fast.startswith(b"v nan inf -inf\nv 0.0 -0.0 0.0001\n")


def test_a_signalling_nan_in_a_float32_file_is_named_not_warned(tmp_path, capsys):
    # (found by the fuzz suite in CI: a binary STL with one coordinate's bytes 0x7f80.... widened
    # to float64 raised numpy's invalid flag, a RuntimeWarning on stderr)
    import struct
    import warnings

    V, F = gallery.octahedron()
    path = tmp_path / "snan.stl"
    meshio = pytest.importorskip("meshio")
    meshio.write(str(path), meshio.Mesh(V, [("triangle", F)]), binary=True)
    data = bytearray(path.read_bytes())
    data[84 + 12 + 4 * 1 : 84 + 12 + 4 * 2] = struct.pack("<I", 0x7F800001)  # face 0, vertex 0, y: a signalling NaN
    path.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        assert main(["check", str(path)]) == 1
    out = capsys.readouterr()
    assert out.err == "" and "NaN" in out.out, out


def _binary_ply(path, V, F, *, order="<", vertex="float", extra=(), count="uchar", index="int", name="vertex_indices",
                trailer=b""):  # fmt: skip
    """A binary PLY written by hand: ``extra`` vertex properties (name, type) after x, y, z, filled with 1s."""
    from conformap.io import PLY_TYPES

    props = [("x", vertex), ("y", vertex), ("z", vertex), *extra]
    endian = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    head = [f"ply\nformat {endian} 1.0\ncomment by hand\nelement vertex {len(V)}"]
    head += [f"property {t} {n}" for n, t in props]
    head += [f"element face {len(F)}", f"property list {count} {index} {name}", "end_header\n"]
    vrec = np.zeros(len(V), dtype=[(n, order + PLY_TYPES[t]) for n, t in props])
    for k, axis in enumerate("xyz"):
        vrec[axis] = V[:, k]
    for n, _ in extra:
        vrec[n] = 1
    frec = np.zeros(len(F), dtype=[("c", order + PLY_TYPES[count]), ("i", order + PLY_TYPES[index], (3,))])
    frec["c"], frec["i"] = 3, F
    path.write_bytes("\n".join(head).encode() + vrec.tobytes() + frec.tobytes() + trailer)
    return path


@pytest.mark.parametrize(
    "kw",
    [{}, {"order": ">", "vertex": "double", "index": "uint", "name": "vertex_index"},
     {"extra": (("nx", "float"), ("red", "uchar"), ("alpha", "uint8")), "count": "uint8", "index": "int32"}],
)  # fmt: skip
def test_binary_ply_of_triangles_is_read_by_records_as_meshio_reads_it(tmp_path, kw):
    # conformap's record reader (meshio parses a binary PLY's faces one by one) takes these files and
    # gives meshio's arrays exactly: either byte order, float or double, extra vertex properties
    meshio = pytest.importorskip("meshio")
    from conformap.io import _read_binary_ply_triangles

    V, F = gallery.bumpy_sphere(1)
    V = V.astype(np.float32).astype(float) if kw.get("vertex", "float") == "float" else V
    path = _binary_ply(tmp_path / "m.ply", V, F, **kw)
    assert _read_binary_ply_triangles(path) is not None
    m = read_mesh(path)
    np.testing.assert_array_equal(m.V, V)
    np.testing.assert_array_equal(m.F, F)
    assert m.V.dtype == np.float64 and m.F.dtype == np.int64
    if kw.get("name") != "vertex_index":  # (meshio 5.3 knows the faces by vertex_indices only)
        ref = meshio.read(path)
        np.testing.assert_array_equal(m.V, ref.points)
        np.testing.assert_array_equal(m.F, ref.cells_dict["triangle"])


def test_other_plys_go_to_meshio(tmp_path, monkeypatch):
    # a quad among the triangles, a file longer or shorter than its header says, another element:
    # meshio reads them (or names what is wrong), as before the record reader
    meshio = pytest.importorskip("meshio")
    from conformap.io import _read_binary_ply_triangles

    V, F = gallery.icosphere(1)
    long = _binary_ply(tmp_path / "long.ply", V, F, trailer=b"\0" * 13)
    assert _read_binary_ply_triangles(long) is None
    # two triangles of a square as one quad (its record 4 indices long) and the rest as they are
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    head = _binary_ply(tmp_path / "q.ply", square, np.array([[0, 1, 4]])).read_bytes().split(b"end_header\n")[0]
    head = head.replace(b"element face 1", b"element face 2")
    faces = bytes([3]) + np.array([0, 1, 4], "<i4").tobytes() + bytes([4]) + np.array([0, 1, 2, 3], "<i4").tobytes()
    vertices = np.zeros(5, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    for k, axis in enumerate("xyz"):
        vertices[axis] = square[:, k]
    (tmp_path / "q.ply").write_bytes(head + b"end_header\n" + vertices.tobytes() + faces)
    assert _read_binary_ply_triangles(tmp_path / "q.ply") is None
    with pytest.raises(NotTriangleMeshError, match="quad"):
        read_mesh(tmp_path / "q.ply")
    write_mesh(tmp_path / "w.ply", V, F)
    text = (tmp_path / "w.ply").read_bytes().replace(b"end_header", b"element edge 0\nend_header")
    (tmp_path / "edge.ply").write_bytes(text)
    assert _read_binary_ply_triangles(tmp_path / "edge.ply") is None
    calls = []
    real = meshio.ply.read
    monkeypatch.setattr(meshio.ply, "read", lambda *a: calls.append(a) or real(*a))
    with pytest.raises(MeshReadError, match="element edge"):  # (meshio's word on it, as before)
        read_mesh(tmp_path / "edge.ply")
    np.testing.assert_array_equal(read_mesh(tmp_path / "w.ply").F, F)
    assert len(calls) == 1  # (w.ply, as write_mesh writes it, by records)


def test_damaged_files_are_named_in_words_not_the_readers_exceptions(tmp_path):
    foreign = ("IndexError", "AssertionError", "FileNotFoundError", "EOFError", "struct.error")
    cases = {"empty.glb": b"", "lh.white": b"\xff\xff\xfe"}
    cases["junk.gltf"] = b'{"asset": {"version": "2.0"}, "buffers": [{"uri": "model.bin", "byteLength": 10}]}'
    expect = {"empty.glb": "empty or cut short", "lh.white": "empty or cut short", "junk.gltf": "names model.bin"}
    for name, data in cases.items():
        if name.endswith((".glb", ".gltf")) and not installed("trimesh"):
            continue
        if name == "lh.white" and not installed("nibabel"):
            continue
        (tmp_path / name).write_bytes(data)
        with pytest.raises(MeshReadError) as caught:
            read_mesh(tmp_path / name)
        assert expect[name] in str(caught.value) and not any(f in str(caught.value) for f in foreign), caught.value
    if installed("nibabel"):
        gii = write_mesh(tmp_path / "a.surf.gii", *gallery.icosphere(1))
        gii.write_text(gii.read_text().replace('Dimensionality="2"', 'Dimensionality="3"', 1))
        with pytest.raises(MeshReadError) as caught:
            read_mesh(gii)
        assert "AssertionError" not in str(caught.value)


def test_the_api_names_bad_arrays_in_its_own_errors():
    from conformap import FaceIndexError, NotTriangleMeshError, OptionError, cotangent_laplacian, export_textured

    V, F = gallery.icosphere(1)
    with pytest.raises(NotTriangleMeshError):
        cotangent_laplacian(V, F[:, :2])
    with pytest.raises(FaceIndexError):
        cotangent_laplacian(V, F + 100)  # (the compiled kernels once read out of bounds here)
    with pytest.raises(OptionError, match="UVMesh"):
        export_textured("x.glb", None)
    with pytest.raises(OptionError, match="progress must be a callable"):
        sphere_map(V, F, progress=5)
