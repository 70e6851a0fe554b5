"""Tangent frames as MikkTSpace makes them, and the tangent-space normal map baked in them."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from _common import DATA
from conformap import gallery, read_mesh, sphere_map
from conformap.mesh.geometry import vertex_normals
from conformap.texture import texture_coordinates
from conformap.texture.bake import _welded, bake
from conformap.texture.tangents import corner_tangents

#: The reference: npm's ``mikktspace`` (MikkTSpace in WebAssembly); CI installs it and names its folder.
REFERENCE = os.environ.get("CONFORMAP_MIKKTSPACE", "")


def _frames(V, F, S=None):
    t = texture_coordinates(V, F, sphere_map(V, F, quality="fast").S if S is None else S)
    N = _welded(vertex_normals, t.V, t.F)
    return t, N, corner_tangents(t.V, t.F, N, t.UV)


def test_a_spheres_tangents_point_east():
    V, F = gallery.icosphere(4)
    t, N, T = _frames(V, F, V)  # (the unit sphere as its own map: east is -y, x)
    P = t.V[t.F]  # (m, 3, 3) the corners
    east = np.stack([-P[..., 1], P[..., 0], np.zeros_like(P[..., 0])], axis=-1)
    away = np.abs(P[..., 2]) < 0.7  # (the poles have no east; near them flat triangles turn it)
    east[away] /= np.linalg.norm(east[away], axis=-1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.sum(T[..., :3] * east, axis=-1)[away], -1, 1)))
    assert angle.max() < 2.5 and np.median(angle) < 0.1
    assert (T[..., 3] == 1).all()  # (latitude up, longitude east: the orientation kept)
    assert np.allclose(np.linalg.norm(T[..., :3], axis=-1), 1)
    assert np.abs(np.sum(T[..., :3] * N[t.F], axis=-1)).max() < 1e-12


def test_a_mirrored_texture_turns_the_sign():
    V, F = gallery.icosphere(2)
    t, N, T = _frames(V, F)
    mirrored = corner_tangents(t.V, t.F, N, t.UV * np.array([-1.0, 1.0]))
    uv = t.UV[t.F]
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    drawn = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] != 0  # (a pole inside: no area, no frame)
    assert np.allclose(mirrored[drawn, :, :3], -T[drawn, :, :3]) and (mirrored[drawn, :, 3] == -T[drawn, :, 3]).all()


SCRIPT = """
const { generateTangents } = require(process.argv[1]);
const fs = require('fs');
const read = (f) => new Float32Array(fs.readFileSync(f).buffer.slice(0));
const [p, n, uv, out] = process.argv.slice(2);
fs.writeFileSync(out, Buffer.from(generateTangents(read(p), read(n), read(uv)).buffer));
"""


@pytest.mark.slow
@pytest.mark.parametrize("name", ["spot", "david_choi"])
def test_the_tangents_are_mikktspaces(tmp_path, name):
    if not (REFERENCE and Path(REFERENCE).is_dir() and shutil.which("node")):
        pytest.skip("needs Node and npm's mikktspace in CONFORMAP_MIKKTSPACE (npm install mikktspace)")
    mf = read_mesh(DATA / f"{name}.obj")
    t, N, T = _frames(mf.V, mf.F)
    files = [tmp_path / f for f in ("p.bin", "n.bin", "uv.bin", "t.bin")]
    for path, a in zip(files, (t.V, N, t.UV), strict=False):
        a.astype(np.float32)[t.F].tofile(path)  # (unindexed, as MikkTSpace takes them)
    subprocess.run(["node", "-e", SCRIPT, REFERENCE, *map(str, files)], check=True, timeout=120)
    R = np.fromfile(files[3], dtype=np.float32).reshape(-1, 3, 4).astype(float)
    cos = np.sum(R[..., :3] * T[..., :3], axis=-1) / np.linalg.norm(R[..., :3], axis=-1)
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    # (the rest: corners of triangles near a pole whose coordinates single precision collapses)
    assert np.mean(angle < 0.1) > 0.995 and np.mean(np.sign(R[..., 3]) == T[..., 3]) > 0.999
    print(json.dumps({"mesh": name, "median": float(np.median(angle)), "within_0.1": float(np.mean(angle < 0.1))}))


@pytest.mark.needs("embreex", "trimesh")
def test_a_viewer_decoding_the_tangent_map_gets_the_fine_normals():
    fine = gallery.bumpy_sphere(5)
    V, F = gallery.bumpy_sphere(2)
    t, N, T = _frames(V, F)
    b = bake(t.V, t.F, t.UV, 256, layers=["normal", "tangent"], source=fine, margin=0)
    c = b.covered
    # as glTF's sample viewer decodes: the interpolated frame, normalised, bitangent w * n x t
    f, w = b.cover.face[c], b.cover.bary[c]
    n = np.einsum("pk,pkc->pc", w, N[t.F[f]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    tan = np.einsum("pk,pkc->pc", w, T[f][..., :3])
    tan = tan - np.sum(tan * n, axis=1, keepdims=True) * n
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    bit = np.where(np.einsum("pk,pk->p", w, T[f][..., 3]) < 0, -1.0, 1.0)[:, None] * np.cross(n, tan)
    x = b.images["tangent"][c] * 2 - 1
    decoded = x[:, :1] * tan + x[:, 1:2] * bit + x[:, 2:] * n
    decoded /= np.linalg.norm(decoded, axis=1, keepdims=True)
    target = b.images["normal"][c] * 2 - 1
    target /= np.linalg.norm(target, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.sum(decoded * target, axis=1), -1, 1)))
    assert np.percentile(angle, 99) < 0.5
    assert np.degrees(np.arccos(np.clip(x[:, 2], -1, 1))).mean() > 1.0  # (the fine mesh's detail: not flat)


@pytest.mark.needs("PIL", "trimesh")
def test_the_baked_gltf_binds_the_normal_texture_with_its_normals(tmp_path, capsys):
    import trimesh

    from conformap.cli import main

    out = tmp_path / "spot.glb"
    args = ["bake", str(DATA / "spot.obj"), "-o", str(out), "--layer", "lighting", "tangent", "--size", "64", "64"]
    assert main([*args, "--quality", "fast", "-q"]) == 0
    assert (tmp_path / "spot.tangent.png").exists()
    g = next(iter(trimesh.load(out).geometry.values()))
    assert g.visual.material.normalTexture is not None and g.visual.material.normalTexture.size == (64, 64)
    assert "vertex_normals" in g._cache or g.vertex_normals.shape == g.vertices.shape
