"""Geometry primitives: edges, areas, shape quality, vertex areas, volume, edge paths."""

import numpy as np
import pytest

from conformap import gallery
from conformap.mesh.geometry import (
    corner_products,
    edge_vectors,
    face_areas,
    shape_quality,
    signed_volume,
    vertex_areas,
)
from conformap.mesh.topology import edge_path_distances, edges


def test_edges_and_signed_volume():
    V, F = gallery.octahedron()
    E, he, count = edges(F)
    assert len(E) == 12 and np.all(count == 2)
    np.testing.assert_array_equal(E[he].min(1), np.minimum(F.ravel(), np.roll(F, -1, 1).ravel()))
    assert signed_volume(V, F) == pytest.approx(4 / 3)
    assert signed_volume(V, F[:, ::-1]) == pytest.approx(-4 / 3)
    # about the centroid: far from the origin the volume keeps its digits
    assert signed_volume(V + 1e6, F) == pytest.approx(4 / 3, rel=1e-6)


def test_areas_add_up_and_quality_ranks_shapes():
    V, F = gallery.icosphere(3)
    A = face_areas(V, F)
    assert A.sum() == pytest.approx(4 * np.pi, rel=5e-3)  # inscribed, so just below
    assert vertex_areas(V, F).sum() == pytest.approx(A.sum())
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0.5, 0.01, 0]])
    q = shape_quality(tri, np.array([[0, 1, 2], [0, 1, 3]]))
    assert q[0] == pytest.approx(1.0) and 0 < q[1] < 0.05


def test_edge_vectors_and_corner_products():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    Ev = edge_vectors(V, F)
    np.testing.assert_allclose(Ev[0, 0], V[2] - V[1])  # opposite corner 0
    dot, cross = corner_products(V, F)
    np.testing.assert_allclose(np.degrees(np.arctan2(cross, dot))[0, 0], 90.0)
    assert np.degrees(np.arctan2(cross, dot)).sum() == pytest.approx(180.0)


def test_edge_paths_bound_the_great_circle_distance():
    V, F = gallery.icosphere(3)
    d = edge_path_distances(V, F, 0)
    exact = np.arccos(np.clip(V @ V[0], -1, 1))
    # (chords are a little shorter than arcs, detours longer)
    assert d[0] == 0 and np.all(d >= 0.99 * exact) and np.all(d < 1.25 * exact + 1e-12)


def _messy_mesh():
    """A mesh of more faces than the compiled kernels' threshold with every problem the checks
    look for: repeated faces (edges of four faces), a second piece, a pinched vertex, holes."""
    V, F = gallery.bumpy_sphere(6)
    V2, F2 = gallery.icosphere(1)
    n = len(V)
    F = np.concatenate([F[5:], F[:20], F2 + n, F2[:3] + n + len(V2), [[0, n, n + 1]]])
    return np.concatenate([V, V2 + 3.0, V2 - 3.0]), F


def test_the_checks_topology_is_the_same_compiled_and_in_numpy(monkeypatch):
    # the counting sorts and union-find of conformap._compiled.kernels give exactly numpy's and scipy's
    import conformap._compiled.kernels as kernels
    from conformap import validate
    from conformap.mesh.geometry import signed_volume, zero_area_faces
    from conformap.mesh.topology import (
        corner_fans,
        edges,
        first_same_face,
        half_edge_pairs,
        stable_order,
        vertex_components,
    )

    if kernels.load() is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    V, F = _messy_mesh()
    assert len(F) >= kernels.MIN_FACES
    Vd = V.copy()
    Vd[F[7, 2]] = 0.5 * (Vd[F[7, 0]] + Vd[F[7, 1]])  # (two faces flat: face 7 and its copy)
    Vd[F[9, 1]] = Vd[F[9, 0]] * (1 + 1e-16)

    def run():
        E, he, count = edges(F)
        pairs = half_edge_pairs(F, (E, he, count))
        return [E, he, count, *pairs, corner_fans(F, pairs), first_same_face(F), vertex_components(E, len(V)),
                zero_area_faces(Vd, F)]  # fmt: skip

    compiled, report = run(), validate(V, F).format()
    closed = gallery.bumpy_sphere(6)
    volume = signed_volume(*closed)
    keys = np.random.default_rng(0).integers(0, 1000, 3 * kernels.MIN_FACES)
    fast_order = stable_order(keys, 1000, kernels=kernels.load())
    assert compiled[2].max() > 2 and 2 <= compiled[-1].sum() < 20  # (edges of four faces; zero-area faces)
    for problem in ("shared by more than two faces", "pinched", "boundary edges", "2 connected components"):
        assert problem in report
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    for a, b in zip(compiled, run(), strict=True):
        np.testing.assert_array_equal(a, b)
    assert validate(V, F).format() == report
    assert signed_volume(*closed) == pytest.approx(volume, rel=1e-12)
    np.testing.assert_array_equal(fast_order, np.argsort(keys, kind="stable"))


def test_a_small_mesh_is_mapped_without_loading_numba():
    # importing numba and loading the compiled code costs about 0.5 s a process: below the
    # kernels' size threshold (faces, not half-edges or corners) no stage may load it
    import subprocess
    import sys

    code = (
        "import sys, conformap; V, F = conformap.gallery.bumpy_sphere(5); assert len(F) < 50000 < 3 * len(F); "
        "conformap.sphere_map(V, F); conformap.validate(V, F); print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
