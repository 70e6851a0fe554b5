"""FreeSurfer and GIFTI surfaces: detection by content, round trips, spheres written as the field expects."""

import numpy as np
import pytest

from conformap import MeshReadError, gallery, read_mesh, sphere_map, write_mesh
from conformap.cli import main
from conformap.io import output_format

nib = pytest.importorskip("nibabel", reason="nibabel (the neuro extra) is part of the test extra")

VOLUME_INFO = {
    "head": np.array([2, 0, 20], dtype=np.int32),
    "valid": "1  # volume info valid",
    "filename": "../mri/filled-pretess255.mgz",
    "volume": np.array([256, 256, 256]),
    "voxelsize": np.array([1.0, 1.0, 1.0]),
    "xras": np.array([-1.0, 0.0, 0.0]),
    "yras": np.array([0.0, 0.0, -1.0]),
    "zras": np.array([0.0, 1.0, 0.0]),
    "cras": np.array([1.5, -17.0, 12.25]),
}


@pytest.fixture(scope="module")
def brain():
    V, F = gallery.brain_like(3)
    return 60 * V, F


def _same_info(a, b):
    assert set(a) == set(b)
    for k in a:
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])) if k != "valid" else a[k] == b[k]


def test_freesurfer_round_trip_is_exact_and_found_by_content(brain, tmp_path):
    from conformap.io.neuro import STAMP

    V, F = brain
    for name in ("lh.white", "surface.pial", "noname"):
        path = write_mesh(tmp_path / name, V, F, format="freesurfer", meta={"volume_info": VOLUME_INFO})
        mf = read_mesh(path)
        assert mf.format == "freesurfer"
        np.testing.assert_array_equal(mf.V, V.astype(np.float32))  # FreeSurfer stores float32
        np.testing.assert_array_equal(mf.F, F)
        _same_info(mf.meta["volume_info"], VOLUME_INFO)
        assert mf.meta["stamp"] == STAMP
    assert read_mesh(tmp_path / "lh.white").meta["structure"] == "CortexLeft"
    # nibabel reads what we write
    coords, faces = nib.freesurfer.read_geometry(str(tmp_path / "lh.white"))
    np.testing.assert_array_equal(faces, F)


@pytest.mark.parametrize("name", ["rh.white.surf.gii", "rh.white.surf.gii.gz"])
def test_gifti_round_trip_keeps_metadata(brain, tmp_path, name):
    V, F = brain
    meta = {"gifti": {"Subject": "sub-01", "AnatomicalStructureSecondary": "GrayWhite"}}
    path = write_mesh(tmp_path / name, V, F, meta=dict(meta, geometric_type="Anatomical"))
    mf = read_mesh(path)
    assert mf.format == "gifti" and mf.meta["structure"] == "CortexRight"  # from the file name
    np.testing.assert_array_equal(mf.V, V.astype(np.float32))
    np.testing.assert_array_equal(mf.F, F)
    g = mf.meta["gifti"]
    assert g["Subject"] == "sub-01" and g["AnatomicalStructureSecondary"] == "GrayWhite"
    assert g["GeometricType"] == "Anatomical" and g["AnatomicalStructurePrimary"] == "CortexRight"
    img = nib.load(str(path))
    assert len(img.darrays) == 2 and img.darrays[0].intent == nib.nifti1.intent_codes["NIFTI_INTENT_POINTSET"]


def test_output_format_by_name_or_forced(tmp_path):
    assert output_format("lh.sphere") == "freesurfer" and output_format("x/rh.sphere.reg") == "freesurfer"
    assert output_format("a.surf.gii") == "gifti" and output_format("a.gii.gz") == "gifti"
    assert output_format("lh.sphere.obj") == "obj" and output_format("anything", "gifti") == "gifti"
    from conformap import MeshWriteError

    with pytest.raises(MeshWriteError, match="unknown mesh format"):
        output_format("sphere")
    with pytest.raises(MeshWriteError, match="unknown format 'vtk'"):
        output_format("a.obj", "vtk")


def test_map_writes_a_freesurfer_sphere_of_radius_100(brain, tmp_path, capsys):
    V, F = brain
    src = write_mesh(tmp_path / "lh.white", V, F, format="freesurfer", meta={"volume_info": VOLUME_INFO})
    obj = write_mesh(tmp_path / "white.obj", V.astype(np.float32).astype(float), F)
    out = tmp_path / "lh.sphere"
    assert main(["map", str(src), "-o", str(out)]) == 0
    assert f"wrote:             {out}" in capsys.readouterr().out
    mf = read_mesh(out)
    assert mf.format == "freesurfer"
    np.testing.assert_allclose(np.linalg.norm(mf.V, axis=1), 100.0, atol=1e-4)
    np.testing.assert_array_equal(mf.F, F)
    _same_info(mf.meta["volume_info"], VOLUME_INFO)
    # the same map as from an OBJ of the same (float32) coordinates, in the same vertex order
    m = sphere_map(read_mesh(obj).V, F)
    np.testing.assert_allclose(mf.V / 100.0, m.S, atol=1e-6)


def test_map_writes_gifti_with_the_side_and_spherical(brain, tmp_path):
    V, F = brain
    src = write_mesh(tmp_path / "rh.white.surf.gii", V, F, meta={"geometric_type": "Anatomical"})
    out = tmp_path / "rh.sphere.surf.gii"
    assert main(["map", str(src), "-o", str(out), "-q", "--quality", "fast"]) == 0
    g = read_mesh(out).meta["gifti"]
    assert g["GeometricType"] == "Spherical" and g["AnatomicalStructurePrimary"] == "CortexRight"
    forced = tmp_path / "sphere.dat"
    assert (
        main(
            [
                "map",
                str(src),
                "-o",
                str(forced),
                "--format",
                "gifti",
                "--structure",
                "CortexLeft",
                "--radius",
                "1",
                "-q",
                "--quality",
                "fast",
            ]
        )
        == 2
    )  # fmt: skip  (.dat is no GIFTI name)
    assert not forced.exists()
    out2 = tmp_path / "sphere.gii"
    assert main(["map", str(src), "-o", str(out2), "--structure", "CortexLeft", "--radius", "1", "-q",
                 "--quality", "fast"]) == 0  # fmt: skip
    mf = read_mesh(out2)
    assert mf.meta["gifti"]["AnatomicalStructurePrimary"] == "CortexLeft"
    np.testing.assert_allclose(np.linalg.norm(mf.V, axis=1), 1.0, atol=1e-6)


def test_truncated_freesurfer_file_is_a_read_error(brain, tmp_path, capsys):
    V, F = brain
    path = write_mesh(tmp_path / "lh.white", V, F, format="freesurfer")
    data = path.read_bytes()
    bad = tmp_path / "lh.broken"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(MeshReadError, match="cannot read as a FreeSurfer surface"):
        read_mesh(bad)
    assert main(["map", str(bad)]) == 2
    assert "lh.broken" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["lh.thickness", "lh.curv.mgh", "lh.curv.mgz", "lh.sulc.shape.gii", "x.npy", "x.txt"])
def test_overlay_round_trip_and_length_check(name, tmp_path):
    from conformap.io.neuro import read_overlay, write_overlay

    values = np.random.default_rng(0).normal(size=642)
    path = write_overlay(tmp_path / name, values)
    back = read_overlay(path, 642)
    exact = name.endswith((".npy", ".txt"))
    np.testing.assert_array_equal(back, values if exact else values.astype(np.float32))
    with pytest.raises(MeshReadError, match=r"642 values for a surface with 700 vertices"):
        read_overlay(path, 700)
    if name == "lh.sulc.shape.gii":
        assert nib.load(str(path)).darrays[0].meta["AnatomicalStructurePrimary"] == "CortexLeft"
    if name == "lh.thickness":  # nibabel reads what we write
        np.testing.assert_array_equal(nib.freesurfer.read_morph_data(str(path)), values.astype(np.float32))


def test_overlay_that_is_not_one_is_a_read_error(brain, tmp_path):
    from conformap.io.neuro import read_overlay

    surface = write_mesh(tmp_path / "lh.white", *brain, format="freesurfer")
    with pytest.raises(MeshReadError, match="not a FreeSurfer morphometry file"):
        read_overlay(surface)
    with pytest.raises(MeshReadError, match="no such file"):
        read_overlay(tmp_path / "lh.missing")


def test_render_colours_by_a_freesurfer_overlay(brain, tmp_path):
    from conformap.io.neuro import write_overlay

    pytest.importorskip("pyvista", reason="rendering needs the render extra (part of the test extra)")
    V, F = brain
    surface = write_mesh(tmp_path / "lh.white", V, F, format="freesurfer")
    curv = write_overlay(tmp_path / "lh.curv", V[:, 2])
    out = tmp_path / "curv.png"
    assert main(["render", str(surface), "--scalar", str(curv), "-o", str(out), "--size", "160", "120", "-q"]) == 0
    assert out.stat().st_size > 0
    short = write_overlay(tmp_path / "lh.short", V[:10, 2])
    assert main(["render", str(surface), "--scalar", str(short), "-o", str(tmp_path / "x.png"), "-q"]) == 2


def test_mean_curvature_signs():
    from conformap.linalg.laplacian import mean_curvature

    V, F = gallery.icosphere(4)
    H = mean_curvature(2.0 * V, F)
    assert np.all(H > 0) and abs(H.mean() - 0.5) < 1e-3  # a sphere of radius 2: 1/2 everywhere
    assert np.all(mean_curvature(2.0 * V, F[:, ::-1]) < 0)  # faces turned inward: the sign turns
    # a saddle z = x^2 - y^2 / 2 with its normal up: H = -(f_xx + f_yy) / 2 = -0.5 at the centre
    g = np.linspace(-0.2, 0.2, 41)
    X, Y = np.meshgrid(g, g)
    Vs = np.column_stack([X.ravel(), Y.ravel(), X.ravel() ** 2 - 0.5 * Y.ravel() ** 2])
    idx = np.arange(41 * 41).reshape(41, 41)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    Fs = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    centre = idx[20, 20]
    assert mean_curvature(Vs, Fs)[centre] == pytest.approx(-0.5, abs=0.02)
    # z = x^2 + y^2 (a bowl opening towards its normal) against z = -(x^2 + y^2): opposite signs
    Vb = Vs.copy()
    Vb[:, 2] = X.ravel() ** 2 + Y.ravel() ** 2
    Hb = mean_curvature(Vb, Fs)[centre]
    Vb[:, 2] *= -1
    assert Hb == pytest.approx(-2.0, abs=0.05) and mean_curvature(Vb, Fs)[centre] == pytest.approx(2.0, abs=0.05)


def test_distortion_overlays_add_up_to_the_report(brain, tmp_path, capsys):
    import json

    from conformap.io.neuro import read_overlay
    from conformap.mesh.distortion import vertex_distortion
    from conformap.mesh.geometry import vertex_areas

    V, F = brain
    src = write_mesh(tmp_path / "lh.white", V, F, format="freesurfer")
    prefix = tmp_path / "lh.conformap"
    assert main(["map", str(src), "--write-distortion", str(prefix), "--json", "-q", "--quality", "fast"]) == 0
    rep = json.loads(capsys.readouterr().out)
    n = len(V)
    areal, angle, curv = (read_overlay(f"{prefix}.{k}", n) for k in ("areal", "angle", "curv"))
    ov = rep["distortion_overlays"]
    assert ov["angle"]["mean"] == pytest.approx(angle.mean(), rel=1e-6)
    # corner-weighted, the per-vertex angle errors are the report's mean corner error
    corners = np.bincount(F.ravel(), minlength=n)
    assert np.sum(angle * corners) / corners.sum() == pytest.approx(rep["distortion"]["angle_mean"], rel=1e-5)
    # the sphere's vertex-area shares sum to one: sum 2^areal * (the surface's share) = 1
    a = vertex_areas(read_mesh(src).V, F)
    assert np.sum(2.0**areal * a / a.sum()) == pytest.approx(1.0, rel=1e-5)
    from conformap.linalg.laplacian import mean_curvature

    np.testing.assert_allclose(curv, mean_curvature(read_mesh(src).V, F), rtol=1e-6, atol=1e-6)  # (float32 file)
    # vertex order is the input's: permuted vertices give permuted overlays
    S = sphere_map(V, F, quality="fast").S
    perm = np.random.default_rng(0).permutation(n)
    inv = np.argsort(perm)
    d0, d1 = vertex_distortion(V, S, F), vertex_distortion(V[perm], S[perm], inv[F])
    np.testing.assert_allclose(d1["areal"], d0["areal"][perm], atol=1e-9)
    np.testing.assert_allclose(d1["angle"], d0["angle"][perm], atol=1e-9)


def test_gifti_distortion_overlays_carry_the_side_given(brain, tmp_path):
    nib = pytest.importorskip("nibabel")
    V, F = brain
    src = write_mesh(tmp_path / "white.obj", V, F)  # no side in the name or the file
    prefix = tmp_path / "d"
    argv = ["map", str(src), "--write-distortion", str(prefix), "--overlay-format", "gifti", "--structure",
            "CortexRight", "-q", "--quality", "fast"]  # fmt: skip
    assert main(argv) == 0
    img = nib.load(f"{prefix}.areal.shape.gii")
    assert img.meta["AnatomicalStructurePrimary"] == "CortexRight"
    assert img.darrays[0].meta["AnatomicalStructurePrimary"] == "CortexRight"
