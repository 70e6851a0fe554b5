"""Projections: stereographic both ways (exact at the poles), homogeneous coordinates, lon/lat."""

import numpy as np
import pytest

from conformap.mesh.projection import (
    homogeneous_ratio,
    homogeneous_to_sphere,
    inverse_stereographic,
    sphere_to_homogeneous,
    sphere_to_plane,
    spherical_coordinates,
)


def test_round_trips_keep_precision_near_both_poles():
    z = np.array([0, 1e-9, 1e-9j, 0.5 - 0.25j, 3 + 4j, 1e9, -2e12j])
    S = inverse_stereographic(z)
    assert np.abs(np.linalg.norm(S, axis=1) - 1).max() < 1e-15
    np.testing.assert_allclose(sphere_to_plane(S), z, rtol=1e-12, atol=1e-24)
    np.testing.assert_allclose(homogeneous_to_sphere(sphere_to_homogeneous(S)), S, atol=1e-15)


def test_north_pole_is_infinity():
    z = sphere_to_plane(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]))
    assert np.isinf(z[0]) and z[1] == 0
    assert np.isinf(homogeneous_ratio(np.array([1.0 + 0j]), np.array([0j])))[0]


def test_spherical_coordinates():
    lon, lat = spherical_coordinates(np.array([[1.0, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, -1]]))
    np.testing.assert_allclose(lon[:3], [0, np.pi / 2, np.pi])
    np.testing.assert_allclose(lat, [0, 0, 0, -np.pi / 2])
    # slightly off the sphere (rounding) never gives NaN
    lon, lat = spherical_coordinates(np.array([[0, 0, 1 + 1e-15]]))
    assert lat[0] == pytest.approx(np.pi / 2)


def test_texture_and_refine_use_these_projections_not_the_pipeline():
    import ast
    from pathlib import Path

    import conformap

    src = Path(conformap.__file__).parent
    texture = {
        "conformap.mesh.projection",
        "conformap._optional",
        "conformap._exceptions",
        "conformap.texture.octahedral",
    }
    for paths, allowed in (([src / "texture" / "__init__.py"], texture), (sorted((src / "refine").glob("*.py")), None)):
        trees = [ast.parse(path.read_text()) for path in paths]
        used = {n.module for t in trees for n in ast.walk(t) if isinstance(n, ast.ImportFrom)}
        used = {u for u in used if u.startswith("conformap")}
        assert not used & {"conformap.maps.sphere", "conformap.maps.stages"} and "conformap.mesh.projection" in used
        if allowed is not None:
            assert used <= allowed, used


@pytest.mark.parametrize(
    "c", [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 2.0, 2.0), (0.0, 1.0, 1e-9), (1e-4, 1e-4, 1.0), (0.0, 1e-7, 1.0)]
)
def test_rotation_to_south_is_a_rotation_taking_c_down(c):
    from conformap.mesh.projection import rotation_to_south

    c = np.array(c) / np.linalg.norm(c)
    R = rotation_to_south(c)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ c, [0.0, 0.0, -1.0], atol=1e-12)
