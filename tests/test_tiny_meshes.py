"""Every tiny closed mesh maps, in every face order and orientation (issue: 6 of a regular
tetrahedron's 48 orderings once ended in an inaccurate Dirichlet solve)."""

import itertools

import numpy as np
import pytest

from conformap import gallery, sphere_map
from conformap.mesh.distortion import degree
from conformap.mesh.geometry import orientation


def _cube():
    V = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    return V, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def _orders(F, count):
    """Every face order where there are few, else ``count`` of them; each in three corner rotations."""
    if len(F) <= 4:
        perms = [list(p) for p in itertools.permutations(range(len(F)))]
    else:
        perms = [np.random.default_rng(k).permutation(len(F)) for k in range(count)]
    return [np.roll(F[p], k % 3, axis=1) for k, p in enumerate(perms)]


def _check(V, F, **kw):
    m = sphere_map(V, F, **kw)
    assert np.count_nonzero(orientation(m.S, m.F) <= 0) == 0
    assert degree(m.S, m.F) == pytest.approx(1.0, abs=1e-9)
    assert np.abs(np.linalg.norm(m.S, axis=1) - 1).max() < 1e-12


@pytest.mark.parametrize("inward", [False, True])
def test_a_regular_tetrahedron_maps_in_every_face_order(inward):
    V, F = gallery.tetrahedron()
    for G in _orders(F[:, ::-1] if inward else F, 0):
        _check(V, G)
        _check(V, G, solver="cg")


@pytest.mark.parametrize("solid", ["octahedron", "cube"])
@pytest.mark.parametrize("inward", [False, True])
def test_the_octahedron_and_the_cube_map_in_many_face_orders(solid, inward):
    V, F = gallery.octahedron() if solid == "octahedron" else _cube()
    for G in _orders(F[:, ::-1] if inward else F, 24):
        _check(V, G)
