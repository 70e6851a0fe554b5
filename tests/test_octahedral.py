"""The octahedral layout: the sphere onto one square, continuous across its seams, no pole fans."""

import numpy as np
import pytest

from _common import DATA
from conformap import gallery, read_mesh, sphere_map
from conformap.texture import checkerboard, octahedral_image, sample_texture, texture_coordinates
from conformap.texture.bake import bake
from conformap.texture.octahedral import (
    octahedral_points,
    octahedral_uv,
    singular_faces,
    square_uv,
)


def _unit(n, seed=0):
    P = np.random.default_rng(seed).normal(size=(n, 3))
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def test_the_layout_is_one_to_one_onto_the_square():
    S = _unit(20000)
    q = octahedral_uv(S)
    assert q.min() >= 0 and q.max() <= 1
    assert np.abs(octahedral_points(q) - S).max() < 1e-12
    poles = octahedral_uv(np.array([[0, 0, 1.0], [0, 0, -1.0]]))
    assert np.allclose(poles[0], 0.5) and np.allclose(np.abs(poles[1] - 0.5), 0.5)


@pytest.mark.parametrize("edge", range(4))
def test_the_picture_goes_on_across_each_edge_of_the_square(edge):
    # a step out of the square, onto the copy beside it, moves as little on the sphere as a step in
    t = np.random.default_rng(edge).uniform(0.01, 0.99, 500)
    on = [np.c_[np.ones_like(t), t], np.c_[t, np.ones_like(t)], np.c_[np.zeros_like(t), t], np.c_[t, np.zeros_like(t)]]
    out = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=float)[edge]
    q, eps = on[edge], 1e-4
    inside, outside = octahedral_points(q - eps * out), octahedral_points(q + eps * out)
    across = np.linalg.norm(outside - inside, axis=1)
    assert across.max() < 10 * eps and across.min() > 0


def _mesh(name):
    if name == "icosphere":
        return gallery.icosphere(4)
    mf = read_mesh(DATA / f"{name}.obj")
    return mf.V, mf.F


@pytest.mark.parametrize("name", ["icosphere", "spot", "david_choi"])
def test_texture_coordinates_in_the_octahedral_layout(name):
    V, F = _mesh(name)
    m = sphere_map(V, F, quality="fast")
    t = texture_coordinates(V, F, m.S, layout="octahedral")
    assert t.layout == "octahedral" and 0 < t.border < 0.5
    assert t.UV.min() >= 0 and t.UV.max() <= 1  # (the border holds every triangle)
    assert np.array_equal(t.V, V[t.vertex_map]) and np.array_equal(t.vertex_map[: len(V)], np.arange(len(V)))
    assert t.F.shape == F.shape and np.array_equal(t.vertex_map[t.F], F)
    singular = singular_faces(m.S, F)
    assert t.pole_inside == len(singular) <= 24
    # the other triangles are drawn the right way round (but a thin one across a kink of the
    # layout, an edge of the octahedron, may turn: none here), where the sphere has them
    uv = t.UV[t.F]
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    regular = np.setdiff1d(np.arange(len(F)), singular)
    assert np.count_nonzero(e1[regular, 0] * e2[regular, 1] - e1[regular, 1] * e2[regular, 0] <= 0) == 0
    centre = octahedral_points(square_uv(uv.mean(axis=1), t.border))
    arc = m.S[F].sum(axis=1)
    arc /= np.linalg.norm(arc, axis=1, keepdims=True)
    reach = np.max(np.linalg.norm(m.S[F] - arc[:, None], axis=2), axis=1)
    assert (np.linalg.norm(centre - arc, axis=1)[regular] < reach[regular]).all()
    assert 0 < t.seam_faces < 0.2 * len(F)


def test_a_latlong_image_redrawn_shows_the_same_picture_on_the_surface():
    V, F = gallery.icosphere(4)
    m = sphere_map(V, F, quality="fast")
    img = checkerboard(1024, (8, 4))
    lat = texture_coordinates(V, F, m.S)
    oct_ = texture_coordinates(V, F, m.S, layout="octahedral")
    a = sample_texture(img, lat.UV[: len(V)])
    b = sample_texture(octahedral_image(img, oct_.border), oct_.UV[: len(V)])
    assert np.mean((a == b).all(axis=1)) > 0.97


def test_a_spheres_normals_baked_in_the_octahedral_layout_are_radial():
    V, F = gallery.icosphere(5)
    t = texture_coordinates(V, F, sphere_map(V, F, quality="fast").S, layout="octahedral")
    b = bake(t.V, t.F, t.UV, 1024, layers=["normal"], margin=0, layout="octahedral", border=t.border)
    P = b.cover.interpolate(t.V, t.F)[b.covered]
    n = b.images["normal"][b.covered] * 2 - 1
    cos = np.sum(P * n, axis=1) / np.linalg.norm(P, axis=1) / np.linalg.norm(n, axis=1)
    assert b.covered.mean() > 0.99  # (the border too: drawn from the copies beside the square)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1.0


@pytest.mark.needs("PIL", "trimesh")
@pytest.mark.parametrize("command", ["texture", "bake"])
def test_the_layout_on_the_command_line(tmp_path, capsys, command):
    import trimesh

    from conformap.cli import main

    out = tmp_path / "spot.glb"
    extra = ["--layer", "lighting", "--size", "128", "128"] if command == "bake" else ["--checker"]
    args = [command, str(DATA / "spot.obj"), "-o", str(out), "--layout", "octahedral", "--quality", "fast"]
    assert main([*args, *extra, "--json"]) == 0
    assert '"layout": "octahedral"' in capsys.readouterr().out
    g = next(iter(trimesh.load(out).geometry.values()))
    image = g.visual.material.baseColorTexture
    assert image.size[0] == image.size[1] and g.visual.uv.min() >= 0 and g.visual.uv.max() <= 1


@pytest.mark.parametrize(
    "extra, words",
    [(["--uv-scale", "2"], "--uv-scale"), (["--layout", "polar"], "--layout")],
)
def test_a_layout_that_cannot_be_is_one_line_and_no_file(tmp_path, capsys, extra, words):
    from conformap.cli import main

    out = tmp_path / "spot.glb"
    args = ["texture", str(DATA / "spot.obj"), "-o", str(out), "--layout", "octahedral", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1 and not any(tmp_path.iterdir())
