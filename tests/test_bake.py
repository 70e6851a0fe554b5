"""Baking on the texture grid (the paper's 5.2): texels find their triangles, layers are the
surface's values there, and the margin carries them across the seams."""

import numpy as np
import pytest

from _common import DATA
from conformap import gallery, read_mesh, sphere_map
from conformap.linalg.laplacian import mean_curvature
from conformap.mesh.geometry import vertex_normals
from conformap.texture import texture_coordinates
from conformap.texture.bake import bake
from conformap.texture.raster import dilate, margin_sources, rasterise


def _textured(V, F, **kw):
    m = sphere_map(V, F, quality="fast", **kw)
    return texture_coordinates(V, F, m.S)


def test_two_triangles_cover_the_square_once_each_texel():
    UV = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    c = rasterise(UV, np.array([[0, 1, 2], [1, 3, 2]]), (64, 32))
    assert c.covered.all() and set(np.unique(c.face)) == {0, 1}
    assert np.allclose(c.bary.sum(axis=2), 1.0) and c.bary.min() >= 0
    # the texel centres' uv back from the barycentric coordinates
    uv = c.interpolate(UV, np.array([[0, 1, 2], [1, 3, 2]]))
    cols, rows = np.meshgrid((np.arange(64) + 0.5) / 64, 1 - (np.arange(32) + 0.5) / 32)
    assert np.abs(uv[..., 0] - cols).max() < 1e-12 and np.abs(uv[..., 1] - rows).max() < 1e-12
    # and the same bytes each run
    again = rasterise(UV, np.array([[0, 1, 2], [1, 3, 2]]), (64, 32))
    assert np.array_equal(again.face, c.face) and np.array_equal(again.bary, c.bary)


@pytest.mark.needs("numba")
@pytest.mark.parametrize("wrap", [True, False])
def test_the_compiled_rasteriser_draws_the_same_texels_and_values(wrap):
    from conformap.backend import NUMPY, resolve_backend

    backend = resolve_backend()
    if backend.kernels is None:
        pytest.skip("CONFORMAP_NUMBA=0: the compiled kernels are off")
    mf = read_mesh(DATA / "spot.obj")
    t = _textured(mf.V, mf.F)
    ours = rasterise(t.UV, t.F, (300, 200), wrap=wrap, backend=NUMPY)
    compiled = rasterise(t.UV, t.F, (300, 200), wrap=wrap, backend=backend)
    assert np.array_equal(compiled.face, ours.face) and np.array_equal(compiled.bary, ours.bary)
    assert ours.covered.mean() > 0.9  # (without wrapping, the date line's copies past u = 1 are cut)
    for values in (t.V, t.V[:, 1]):  # (and the values there, vectors and scalars)
        assert np.array_equal(ours.interpolate(values, t.F, NUMPY), ours.interpolate(values, t.F, backend))


def test_a_seam_copy_past_u_1_draws_at_the_left_edge():
    UV = np.array([[0.9, 0.0], [1.1, 0.0], [1.0, 1.0]])
    c = rasterise(UV, np.array([[0, 1, 2]]), (100, 10))
    assert c.covered[:, :5].any() and c.covered[:, 95:].any() and not c.covered[:, 20:80].any()


def test_the_margin_fills_from_the_nearest_covered_texel_and_wraps_in_u():
    covered = np.zeros((8, 16), bool)
    covered[3:5, 0:2] = True
    img = np.where(covered, 7.0, 0.0)
    out = dilate(img, covered, 2)
    assert out[3, 3] == 7.0 and out[3, 15] == 7.0 and out[3, 14] == 7.0  # (u wraps: column 15 is next to 0)
    assert out[3, 5] == 0.0 and out[0, 0] == 0.0  # (beyond the margin)
    rows, cols = margin_sources(covered, 0)
    assert np.array_equal(rows, np.indices((8, 16))[0])


def test_a_spheres_object_space_normals_are_its_radial_directions():
    V, F = gallery.icosphere(5)
    t = _textured(V, F)
    b = bake(t.V, t.F, t.UV, 1024, layers=["normal"], margin=0)
    n = 2.0 * b.images["normal"] - 1.0
    p = b.cover.interpolate(t.V, t.F)
    p /= np.maximum(np.linalg.norm(p, axis=2, keepdims=True), 1e-300)
    cosine = np.clip((n * p).sum(axis=2)[b.covered] / np.linalg.norm(n, axis=2)[b.covered], -1, 1)
    assert b.covered.mean() > 0.98 and np.degrees(np.arccos(cosine)).max() < 1.0


def test_baked_curvature_read_back_at_the_vertices():
    mf = read_mesh(DATA / "spot.obj")
    t = _textured(mf.V, mf.F, balance=1)
    H = mean_curvature(mf.V, mf.F)
    b = bake(t.V, t.F, t.UV, 1024, layers=["curvature"])
    img = b.images["curvature"]
    col = np.minimum((np.mod(t.UV[:, 0], 1.0) * 1024).astype(int), 1023)
    row = np.clip(((1.0 - t.UV[:, 1]) * 1024).astype(int), 0, 1023)
    err = (np.abs(img[row, col] - H[t.vertex_map]) / np.ptp(H))[: len(mf.V)]  # (each input vertex's own uv)
    # (a triangle smaller than a texel shows its neighbour's values: a few vertices)
    assert np.median(err) < 1e-3 and np.mean(err < 0.01) > 0.96


def test_lighting_is_brighter_facing_the_light_and_the_texture_shades():
    V, F = gallery.icosphere(4)
    t = _textured(V, F)
    b = bake(t.V, t.F, t.UV, 128, layers=["lighting", "normal"], lights=[((0.0, 0.0, 1.0), 1.0)], ambient=0.0)
    n = 2.0 * b.images["normal"] - 1.0
    lit = b.images["lighting"].mean(axis=2)
    up, down = b.covered & (n[..., 2] > 0.8), b.covered & (n[..., 2] < -0.2)
    assert lit[up].min() > 0.75 and lit[down].max() == 0.0
    red = np.zeros((8, 8, 3), np.uint8)
    red[..., 0] = 255
    tinted = bake(t.V, t.F, t.UV, 128, layers=["lighting"], image=red).images["lighting"]
    assert tinted[..., 1:].max() == 0.0 and tinted[..., 0].max() > 0.5


@pytest.mark.parametrize("kw, words", [({"size": 0}, "1 to 16384"), ({"layers": ["shiny"]}, "unknown layers")])
def test_bad_bake_arguments_name_the_problem(kw, words):
    V, F = gallery.icosphere(1)
    t = _textured(V, F)
    with pytest.raises(ValueError, match=words):
        bake(t.V, t.F, t.UV, **{"size": 16, **kw})


def test_vertex_normals_of_a_sphere_point_out():
    V, F = gallery.icosphere(3)
    assert np.min(np.sum(vertex_normals(V, F) * V, axis=1)) > 0.999


@pytest.mark.needs("PIL", "trimesh")
def test_bake_command_writes_the_mesh_and_the_layers_at_once(tmp_path, capsys):
    import json

    from PIL import Image

    from conformap.cli import main

    out = tmp_path / "spot.obj"
    args = ["bake", str(DATA / "spot.obj"), "-o", str(out), "--layer", "lighting", "normal", "curvature"]
    assert main([*args, "--size", "256", "256", "--quality", "fast", "--balance", "1", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["spot.obj", "spot.mtl", "spot.png", "spot.vertex_map.txt", "spot.normal.png",
                            "spot.curvature.png", "spot.curvature.16.png"])  # fmt: skip
    assert rep["bake"]["size"] == [256, 256] and rep["distortion"]["flipped"] == 0
    # the 16-bit data image gives the curvature back at the vertices, through the report's range
    layer = rep["bake"]["layers"]["curvature"]
    data = np.asarray(Image.open(tmp_path / "spot.curvature.16.png"), dtype=float)
    assert data.dtype == float and data.max() == 65535.0
    mf = read_mesh(DATA / "spot.obj")
    vmap = np.loadtxt(tmp_path / "spot.vertex_map.txt", dtype=int)
    import trimesh

    loaded = trimesh.load(out, process=False)  # (the OBJ + MTL load with their image)
    assert isinstance(loaded.visual.material.image, Image.Image) and loaded.visual.material.image.size == (256, 256)
    vt = np.array([ln.split()[1:3] for ln in out.read_text().splitlines() if ln.startswith("vt ")], float)
    assert len(vt) == len(vmap)
    UV = vt[: len(mf.V)]
    col = np.minimum((np.mod(UV[:, 0], 1.0) * 256).astype(int), 255)
    row = np.clip(((1.0 - UV[:, 1]) * 256).astype(int), 0, 255)
    back = layer["min"] + (layer["max"] - layer["min"]) * data[row, col] / 65535.0
    H = mean_curvature(mf.V, mf.F)
    assert np.median(np.abs(back - H)) < 0.01 * np.ptp(H)
    normal = np.asarray(Image.open(tmp_path / "spot.normal.png"))
    assert normal.shape == (256, 256, 3) and normal.std() > 20


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--size", "0", "0"], "--size"),
        (["--margin", "-1"], "--margin"),
        (["--overlay", "missing.npy"], "missing.npy"),
        (["--layer", "curvature", "--overlay", "a/curvature.npy"], "one name"),
    ],
)
def test_bad_bake_input_is_one_line_and_nothing_written(tmp_path, capsys, extra, words):
    from conformap.cli import main

    if "a/curvature.npy" in extra:
        (tmp_path / "a").mkdir()
        np.save(tmp_path / "a" / "curvature.npy", np.ones(2930))
    extra = [str(tmp_path / e) if e.endswith(".npy") else e for e in extra]
    out = tmp_path / "o" / "spot.glb"
    out.parent.mkdir()
    assert main(["bake", str(DATA / "spot.obj"), "-o", str(out), "--quality", "fast", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1 and not any(out.parent.iterdir())


@pytest.mark.needs("PIL", "trimesh")
def test_a_bake_that_cannot_write_one_file_writes_none(tmp_path, capsys):
    from conformap.cli import main

    (tmp_path / "spot.normal.png").mkdir()  # (a folder where one of the images goes)
    assert main(["bake", str(DATA / "spot.obj"), "-o", str(tmp_path / "spot.glb"), "--quality", "fast"]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spot.normal.png"]
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.needs("embreex", "trimesh")
def test_occlusion_is_open_on_a_sphere_and_dark_inside_a_vase():
    V, F = gallery.icosphere(4)
    t = _textured(V, F)
    o = bake(t.V, t.F, t.UV, 128, layers=["occlusion"], samples=16).images["occlusion"]
    assert np.abs(o - 1.0).max() <= 0.01
    V, F = gallery.vase()
    t = _textured(V, F, north=0, south=len(V) - 1)
    b = bake(t.V, t.F, t.UV, 256, layers=["occlusion", "normal"], samples=32)
    p, n = b.cover.interpolate(t.V, t.F), 2.0 * b.images["normal"] - 1.0
    radial = p[..., :2] / np.maximum(np.linalg.norm(p[..., :2], axis=2, keepdims=True), 1e-12)
    facing = (n[..., :2] * radial).sum(axis=2)  # (> 0 on the outer wall, < 0 on the inner)
    wall = b.covered & (p[..., 2] > 0.3) & (p[..., 2] < 1.8)
    o = b.images["occlusion"]
    assert o[wall & (facing > 0.7)].mean() > 0.95 > 0.3 > o[wall & (facing < -0.7)].mean()
    again = bake(t.V, t.F, t.UV, 256, layers=["occlusion"], samples=32).images["occlusion"]
    assert np.array_equal(again, o)  # (the same image each run)


@pytest.mark.needs("embreex", "trimesh", "PIL")
def test_a_baked_gltf_binds_its_occlusion(tmp_path, capsys):
    import json
    import struct

    from conformap.cli import main

    out = tmp_path / "spot.glb"
    args = ["bake", str(DATA / "spot.obj"), "-o", str(out), "--layer", "lighting", "occlusion", "--samples", "4"]
    assert main([*args, "--size", "64", "64", "--quality", "fast", "-q"]) == 0
    data = out.read_bytes()
    n = struct.unpack("<I", data[12:16])[0]
    (material,) = json.loads(data[20 : 20 + n])["materials"]
    assert material["occlusionTexture"]["index"] != material["pbrMetallicRoughness"]["baseColorTexture"]["index"]
    assert (tmp_path / "spot.occlusion.png").exists()


@pytest.mark.needs("embreex", "trimesh", "pyvista")
def test_a_coarse_copy_baked_from_its_fine_original_has_its_normals():
    from scipy.spatial import cKDTree

    from conformap.cli.gallery import _decimated

    Vf, Ff = gallery.bumpy_sphere(5, amplitude=0.25, frequency=5)
    ((Vc, Fc),) = _decimated((Vf, Ff), [len(Ff) // 20])  # (5% of the faces)
    t = _textured(Vc, Fc)
    Nf, tree = vertex_normals(Vf, Ff), cKDTree(Vf)

    def within_10_degrees(source):
        b = bake(t.V, t.F, t.UV, 512, layers=["normal"], source=source, margin=0)
        n = 2.0 * b.images["normal"][b.covered] - 1.0
        _, near = tree.query(b.cover.interpolate(t.V, t.F)[b.covered])  # (the fine surface's normal there)
        cosine = (n * Nf[near]).sum(axis=1) / np.linalg.norm(n, axis=1)
        return np.mean(cosine > np.cos(np.radians(10.0)))

    assert within_10_degrees((Vf, Ff)) > 0.95 > within_10_degrees(None)


@pytest.mark.needs("embreex", "trimesh", "pyvista", "PIL")
def test_bake_from_a_finer_mesh_on_the_command_line(tmp_path, capsys):
    from conformap import write_mesh
    from conformap.cli import main
    from conformap.cli.gallery import _decimated

    Vf, Ff = gallery.bumpy_sphere(4)
    ((Vc, Fc),) = _decimated((Vf, Ff), [len(Ff) // 10])
    write_mesh(tmp_path / "fine.obj", Vf, Ff[:, ::-1])  # (inward: the source is turned outward)
    write_mesh(tmp_path / "coarse.obj", Vc, Fc)
    out = tmp_path / "coarse_baked.glb"
    args = ["bake", str(tmp_path / "coarse.obj"), "-o", str(out), "--from", str(tmp_path / "fine.obj")]
    assert main([*args, "--layer", "normal", "--size", "128", "128", "--quality", "fast", "-q"]) == 0
    assert (tmp_path / "coarse_baked.normal.png").exists()
    from conformap.job.bake import _source
    from conformap.mesh.geometry import signed_volume

    assert signed_volume(*_source(str(tmp_path / "fine.obj"))) > 0
    assert main([*args, "--cage", "0", "--quality", "fast"]) == 2
    assert "--cage" in capsys.readouterr().err


def _footprints(UV, F, size, wrap=True):
    """The four texels bilinear filtering reads at points inside every triangle (its centre and near
    each corner), u repeating if ``wrap`` (else clamped, as v is)."""
    w, h = size
    weights = np.array([[1 / 3, 1 / 3, 1 / 3], [0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]])
    pts = np.einsum("kj,fjc->fkc", weights, UV[F]).reshape(-1, 2)
    x, y = pts[:, 0] * w - 0.5, (1.0 - pts[:, 1]) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    cols = np.stack([x0, x0 + 1, x0, x0 + 1], axis=1)
    cols = np.mod(cols, w) if wrap else np.clip(cols, 0, w - 1)
    rows = np.clip(np.stack([y0, y0, y0 + 1, y0 + 1], axis=1), 0, h - 1)
    return rows, cols


@pytest.mark.parametrize("layout, size", [("latlong", (256, 128)), ("octahedral", (256, 256))])
@pytest.mark.parametrize("name", ["spot", "icosphere"])
def test_bilinear_filtering_across_the_seams_reads_no_background(layout, size, name):
    mf = read_mesh(DATA / "spot.obj")
    V, F = gallery.icosphere(3) if name == "icosphere" else (mf.V, mf.F)
    m = sphere_map(V, F, quality="fast")
    t = texture_coordinates(V, F, m.S, layout=layout)
    ones = {"one": np.ones(len(t.V))}
    rows, cols = _footprints(t.UV, t.F, size, wrap=layout == "latlong")
    for margin in (16, 0):
        b = bake(t.V, t.F, t.UV, size, layers=["one"], values=ones, margin=margin, layout=layout, border=t.border)
        read = b.images["one"][rows, cols]
        if margin:
            assert np.count_nonzero(read == 0) == 0
        elif layout == "latlong":  # (without the margin the date line does: the test can fail)
            assert np.count_nonzero(read == 0) > 0


@pytest.mark.needs("PIL", "trimesh")
def test_a_bake_writes_the_same_bytes_each_run_and_its_mask(tmp_path, capsys):
    from conformap.cli import main

    runs = []
    for k in range(2):
        out = tmp_path / str(k) / "spot.obj"
        out.parent.mkdir()
        args = ["bake", str(DATA / "spot.obj"), "-o", str(out), "--layer", "lighting", "normal", "curvature"]
        assert main([*args, "--mask", "--size", "128", "64", "--quality", "fast", "-q"]) == 0
        runs.append({p.name: p.read_bytes() for p in out.parent.iterdir()})
    assert runs[0] == runs[1] and "spot.mask.png" in runs[0]
