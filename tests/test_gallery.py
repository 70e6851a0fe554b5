"""Built-in surfaces: valid and of the topology each promises, deterministic."""

import numpy as np
import pytest

from conformap import gallery, validate


@pytest.mark.parametrize(
    "make",
    [
        gallery.tetrahedron, gallery.octahedron, gallery.icosahedron, lambda: gallery.icosphere(2),
        lambda: gallery.ellipsoid((2.0, 1.0, 0.5), 2), lambda: gallery.bumpy_sphere(2), lambda: gallery.tooth(3),
        lambda: gallery.brain_like(3), lambda: gallery.vase(24, 8), gallery.pycortex_brain,
    ],
)  # fmt: skip
def test_sphere_like_surfaces_are_valid_and_outward(make):
    V, F = make()
    rep = validate(V, F)
    assert rep.valid, rep.format()
    assert rep.genus == 0 and not rep.inward
    V2, F2 = make()
    np.testing.assert_array_equal(V, V2)
    np.testing.assert_array_equal(F, F2)


def test_icosphere_sizes_and_radius():
    for k in range(4):
        V, F = gallery.icosphere(k)
        assert len(V) == 10 * 4**k + 2 and len(F) == 20 * 4**k
        np.testing.assert_allclose(np.linalg.norm(V, axis=1), 1.0)


def test_subdivide_keeps_the_shape_the_vertices_and_the_orientation():
    from conformap.mesh.geometry import signed_volume

    V, F = gallery.bumpy_sphere(2)
    V2, F2 = gallery.subdivide(V, F, times=2)
    assert len(V2) == 16 * (len(V) - 2) + 2 and len(F2) == 16 * len(F)
    np.testing.assert_array_equal(V2[: len(V)], V)  # (the input's vertices first, in order)
    rep = validate(V2, F2)
    assert rep.valid and rep.genus == 0 and not rep.inward
    assert signed_volume(V2, F2) == pytest.approx(signed_volume(V, F), rel=1e-12)  # (flat splits)
    assert gallery.subdivide(V, F, times=0)[0] is not None and len(gallery.subdivide(V, F, 0)[1]) == len(F)


def test_invalid_examples_are_what_they_say():
    assert validate(*gallery.torus()).genus == 1
    rep = validate(*gallery.two_spheres())
    assert rep.n_components == 2 and rep.problems[0].error.__name__ == "DisconnectedError"
