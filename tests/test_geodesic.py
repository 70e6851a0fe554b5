"""Heat-method geodesic distances against exact ones, and the poles they choose."""

import numpy as np
import pytest

from conformap import gallery, sphere_map
from conformap.linalg.geodesic import HeatGeodesics, geodesic_distances
from conformap.mesh.topology import edge_path_distances


def test_sphere_distances_match_great_circles_and_beat_edge_paths():
    V, F = gallery.icosphere(4)
    exact = np.arccos(np.clip(V @ V[7], -1, 1))
    heat = geodesic_distances(V, F, 7)
    edge = edge_path_distances(V, F, 7)
    assert heat[7] == 0.0
    assert np.abs(heat - exact).max() < 0.05 * np.pi
    assert np.abs(heat - exact).mean() < 0.5 * np.abs(edge - exact).mean()
    assert exact[int(np.argmax(heat))] > np.pi - 0.1


def test_distance_from_a_point_interpolates_its_corners():
    V, F = gallery.icosphere(3)
    g = HeatGeodesics(V, F)
    bary = np.array([0.6, 0.3, 0.1])
    d = g.distances((5, bary))
    p = bary @ V[F[5]]
    exact = np.arccos(np.clip(V @ (p / np.linalg.norm(p)), -1, 1))
    assert abs(float(bary @ d[F[5]])) < 1e-12
    assert np.abs(d - exact).max() < 0.1


def test_default_south_is_the_far_end_of_an_ellipsoid():
    V, F = gallery.ellipsoid((3.0, 1.0, 0.8), 3)
    north = int(np.argmax(V[:, 0]))
    m = sphere_map(V, F, north=north)
    assert V[m.poles[1], 0] == pytest.approx(V[:, 0].min(), abs=0.05)
    np.testing.assert_allclose(m.S[m.poles[1]], [0, 0, -1], atol=1e-12)


def test_multigrid_maps_find_the_same_distances():
    # (The heat step stays a factorisation with every solver: CG's residual is relative to the
    # whole right-hand side, and far from the source the heat is tiny, so its gradient's direction
    # there would be lost: 2.5% off at the far side of an icosphere, measured. Only the Poisson
    # step goes through the multigrid solver.)
    pytest.importorskip("pyamg", reason="pyamg (the amg extra) is not installed")
    from conformap.linalg.solve import LaplacianSolver

    V, F = gallery.icosphere(4)
    heat = HeatGeodesics(V, F)
    amg = HeatGeodesics(V, F, solver=LaplacianSolver(heat.D, "amg"))
    np.testing.assert_allclose(amg.distances(7), heat.distances(7), atol=1e-8)
    m = sphere_map(V, F, solver="amg", north=7)
    assert m.distortion()["flipped"] == 0 and m.S[7] @ [0, 0, 1] > 1 - 1e-9


def test_default_poles_cost_the_map_no_refactorisation(monkeypatch):
    # The poles' Poisson solves use the map's own factorisation, whose analysis the puncture
    # correction and the refinement's preconditioner take in turn: found before them, the map's
    # cotangent matrix is factorised once (found after, it was factorised again for them).
    from conformap.linalg import solve

    numeric = []
    original = solve.SPDFactor._numeric

    def counted(self, *args, **kwargs):
        numeric.append(self.what)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(solve.SPDFactor, "_numeric", counted)
    V, F = gallery.bumpy_sphere(2)
    m = sphere_map(V, F, north=3, quality="fast")
    if m.solve.backend != "cholmod":
        pytest.skip("SuperLU keeps one factorisation per matrix (no shared analysis to refactorise)")
    assert numeric.count("the cotangent matrix") == 1
    assert "the refinement's preconditioner" in numeric  # (the analysis was taken over in between)
    south = HeatGeodesics(V, F).distances(3)
    assert m.poles[1] == int(np.argmax(south))  # (the default south: farthest from the north)


@pytest.mark.parametrize("quality", ["fast", "balanced"])
def test_a_north_pole_at_a_sharp_tip_keeps_the_map_good(quality):
    # The conformal method's puncture does not follow a chosen north pole: punctured next to the
    # tip of a long ellipsoid its map had 13 flipped triangles and a mean angle error of 28.7
    # degrees (against 3.1-3.8 without poles); the paper's method still punctures there.
    V, F = gallery.ellipsoid((6.0, 1.0, 1.0), 3)
    tip = int(np.argmax(V[:, 0]))
    m = sphere_map(V, F, north=tip, quality=quality)
    d, free = m.distortion(), sphere_map(V, F, quality=quality).distortion()
    assert d["flipped"] == 0 and abs(d["degree"] - 1) < 1e-9
    assert d["angle_mean"] < 1.2 * free["angle_mean"]
    np.testing.assert_allclose(m.S[tip], [0, 0, 1], atol=1e-12)
    paper = sphere_map(V, F, north=tip, method="paper")
    assert tip in F[paper.puncture_face]
