"""The one orientation test (geometry.orientation): exact signs, used by the map, checks and reports."""

from fractions import Fraction

import numpy as np
import pytest

from conformap import gallery, sphere_map
from conformap.mesh.distortion import distortion_summary, flipped_faces, planar_summary
from conformap.mesh.geometry import orientation, planar_orientation


def _exact_signs(P, F):
    out = []
    for f in F:
        (a, b, c) = ([Fraction(float(t)) for t in P[k]] for k in f)
        d = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
        out.append((d > 0) - (d < 0))
    return np.array(out)


def test_signs_are_exact_for_tiny_and_nearly_degenerate_triangles():
    rng = np.random.default_rng(7)
    centres = rng.normal(size=(200, 3))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    # tiny triangles: corners within 1e-9 .. 1e-15 of each other, many of them collinear to rounding
    size = 10.0 ** -rng.uniform(9, 15, size=(200, 1, 1))
    P = (centres[:, None, :] + size * rng.normal(size=(200, 3, 3))).reshape(-1, 3)
    # and three points of a great circle, each nudged by at most an ulp
    t = rng.uniform(0, 2 * np.pi, size=(200, 3))
    ring = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=2).reshape(-1, 3)
    ring[:, 2] = rng.choice([-1, 0, 1], size=len(ring)) * 5e-324
    P = np.vstack([P, ring])
    F = np.arange(len(P)).reshape(-1, 3)
    signs = orientation(P, F)
    np.testing.assert_array_equal(signs, _exact_signs(P, F))
    assert (signs == 0).any() and (signs == 1).any() and (signs == -1).any()  # (every case was met)


def test_a_face_on_a_great_circle_is_flipped_and_counted_so():
    t = 2 * np.pi * np.arange(3) / 3
    S = np.vstack([np.column_stack([np.cos(t), np.sin(t), 0 * t]), [0, 0, -1]])
    F = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])  # the first covers the northern hemisphere
    assert orientation(S, F).tolist() == [0, 1, 1, 1]
    assert flipped_faces(S, F).tolist() == [0]
    d = distortion_summary(S, S, F)
    assert d["flipped"] == 1 and d["flipped_area"] == pytest.approx(0.5)


def test_planar_orientation_is_the_sign_of_the_signed_area():
    w = np.array([0, 1, 1j, 2 + 2j, 1e-300 + 0j])
    F = np.array([[0, 1, 2], [0, 2, 1], [0, 1, 3], [0, 3, 1], [1, 2, 3], [0, 4, 1]])
    assert planar_orientation(w, F).tolist() == [1, -1, 1, -1, -1, 0]
    loop = np.array([0, 1, 2])
    assert planar_summary(np.column_stack([w.real, w.imag, 0 * w.real]), w, F[:1], loop)["flipped"] == 0


@pytest.mark.parametrize("kernels", ["1", "0"])
@pytest.mark.parametrize("name", ["tetrahedron", "octahedron", "icosphere"])
def test_small_solids_map_flip_free_with_and_without_kernels(name, kernels, monkeypatch):
    """The tetrahedron's median puts its punctured face's corners on the equator: the map must
    move them north, whichever rounding the kernels or numpy give."""
    monkeypatch.setenv("CONFORMAP_NUMBA", kernels)
    V, F = getattr(gallery, name)()
    for quality in ("fast", "balanced"):
        m = sphere_map(V, F, quality=quality)
        assert (orientation(m.S, m.F) > 0).all()
        assert m.distortion()["degree"] == pytest.approx(1.0) and m.distortion()["flipped"] == 0


def test_the_compiled_filter_gives_the_numpy_signs(monkeypatch):
    from conformap._compiled import kernels

    if kernels.load() is None:
        pytest.skip("numba is not installed (the fast extra) or CONFORMAP_NUMBA=0: the numpy code ran instead")
    rng = np.random.default_rng(3)
    V, F = gallery.icosphere(6)  # (40,960 faces: the compiled pass where numba is installed)
    P = V + 1e-13 * rng.normal(size=V.shape)
    P[F[:50, 2]] = P[F[:50, 0]] + 1e-300  # collapsed and underflowing triangles among them
    compiled = orientation(P, F)
    monkeypatch.setenv("CONFORMAP_NUMBA", "0")
    np.testing.assert_array_equal(compiled, orientation(P, F))
