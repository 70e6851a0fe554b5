import numpy as np
import pytest

import conformap
from conformap import (
    DegenerateFaceError,
    DisconnectedError,
    DuplicateFaceError,
    FaceIndexError,
    GenusError,
    MeshError,
    NonFiniteCoordinatesError,
    NonManifoldEdgeError,
    NonManifoldVertexError,
    NotClosedError,
    NotTriangleMeshError,
    OrientationError,
    UnreferencedVertexError,
    gallery,
    sphere_map,
    validate,
)


def octa():
    V, F = gallery.octahedron()
    return V.copy(), F.copy()


def bad_meshes():
    """(name, V, F, error class, regex the message must match)."""
    out = []
    V, F = octa()
    out.append(("flat V", V[:, :2], F, NotTriangleMeshError, r"vertices should have shape \(n, 3\).*\(6, 2\)"))
    out.append(("quads", V, np.array([[0, 1, 2, 3]]), NotTriangleMeshError, r"shape \(m, 3\).*\(1, 4\)"))
    out.append(("float faces", V, F + 0.5, NotTriangleMeshError, "integer vertex indices"))
    out.append(("no faces", V, np.zeros((0, 3), int), NotTriangleMeshError, "m > 0"))
    Vn = V.copy()
    Vn[[2, 4]] = np.nan
    out.append(
        ("nan", Vn, F, NonFiniteCoordinatesError, r"2 vertices have NaN or infinite coordinates \(first: 2, 4\)")
    )
    Fo = F.copy()
    Fo[3, 1] = 6
    out.append(
        (
            "out of range",
            V,
            Fo,
            FaceIndexError,
            r"1 faces use vertex indices outside 0..5 \(0-based: an OBJ file.s 1 is 0 here\) "
            r"\(first faces: 3;",
        )
    )
    Fr = F.copy()
    Fr[5] = [1, 1, 2]
    out.append(
        (
            "repeated index",
            V,
            Fr,
            FaceIndexError,
            r"1 faces repeat a vertex index \(first faces: 5; face 5 is \[1, 1, 2\]",
        )
    )
    Vd = V.copy()
    Vd[4] = (V[0] + V[2]) / 2  # face (0, 2, 4) becomes a segment
    out.append(("zero area", Vd, F, DegenerateFaceError, r"1 faces have zero area \(first: 0\)"))
    out.append(
        (
            "duplicate",
            V,
            np.concatenate([F, F[[2]]]),
            DuplicateFaceError,
            r"1 faces .* \(first: 8; face 8 duplicates face 2\)",
        )
    )
    out.append(
        (
            "fin",
            np.concatenate([V, [[2.0, 2, 2]]]),
            np.concatenate([F, [[0, 2, 6]]]),
            NonManifoldEdgeError,
            r"1 edges are shared by more than two faces \(first: 0-2\)",
        )
    )
    hole = r"3 boundary edges in 1 loop\(s\) \(edges per loop, largest first: \[3\]; first edges: 0-2, 0-4, 2-4\)"
    out.append(("hole", V, F[1:], NotClosedError, hole))
    Vt, Ft = gallery.tetrahedron()
    # two tetrahedra touching at vertex 0; the second is a point reflection, so its faces are reversed
    Vb = np.concatenate([Vt, 2 * Vt[0] - Vt[1:]])
    Fb = np.concatenate([Ft, np.where(Ft == 0, 0, Ft + 3)[:, ::-1]])
    out.append(("bowtie", Vb, Fb, NonManifoldVertexError, r"1 vertices are pinched.*\(first: 0; vertex 0 has 2 fans\)"))
    Ff = F.copy()
    Ff[4] = Ff[4, ::-1]
    out.append(("one face flipped", V, Ff, OrientationError, r"3 edges are used twice in the same direction"))
    out.append(
        (
            "extra vertex",
            np.concatenate([V, [[9.0, 9, 9]]]),
            F,
            UnreferencedVertexError,
            r"1 vertices belong to no face \(first: 6\)",
        )
    )
    out.append(("two spheres", *gallery.two_spheres(), DisconnectedError, r"mesh has 2 connected components"))
    out.append(("torus", *gallery.torus(), GenusError, r"surface has genus 1 \(Euler characteristic 0, expected 2\)"))
    return out


BAD = bad_meshes()


@pytest.mark.parametrize("name, V, F, err, msg", BAD, ids=[b[0] for b in BAD])
def test_each_problem_has_its_error(name, V, F, err, msg):
    rep = validate(V, F)
    assert not rep.valid
    assert rep.problems[0].error is err
    assert issubclass(err, MeshError) and issubclass(err, ValueError)
    with pytest.raises(err, match=msg):
        sphere_map(V, F)


@pytest.mark.parametrize("name, V, F, err, msg", BAD, ids=[b[0] for b in BAD])
def test_validation_leaves_input_untouched(name, V, F, err, msg):
    V0, F0 = np.array(V, copy=True), np.array(F, copy=True)
    validate(V, F)
    np.testing.assert_array_equal(np.asarray(V), V0)
    np.testing.assert_array_equal(np.asarray(F), F0)


def test_huge_finite_coordinates_and_negative_indices_are_told_apart():
    # (the coordinate test sums the coordinates first and the index test takes min and max: a
    # sum that overflows is no NaN, and a negative index is out of range as a large one is)
    V, F = octa()
    rep = validate(V * 1e308, F)
    assert NonFiniteCoordinatesError not in [p.error for p in rep.problems]
    Vi = V.copy()
    Vi[5, 2] = -np.inf
    rep = validate(Vi, F)
    assert rep.problems[0].error is NonFiniteCoordinatesError and rep.problems[0].first == [5]
    Fn = F.copy()
    Fn[[2, 6], 0] = -1
    rep = validate(V, Fn)
    assert rep.problems[0].error is FaceIndexError and rep.problems[0].first == [2, 6]


def test_every_problem_is_listed_not_just_the_first():
    V, F = gallery.octahedron()
    V = np.concatenate([V, [[9.0, 9, 9]]])
    rep = validate(V, F[1:])  # a hole and an unreferenced vertex
    assert [p.error for p in rep.problems] == [NotClosedError, UnreferencedVertexError]
    with pytest.raises(NotClosedError, match="and 1 more problem"):
        rep.raise_first()
    d = rep.to_dict()
    assert d["valid"] is False and d["problems"][0]["first"] == [[0, 2], [0, 4], [2, 4]]


def test_topology_of_valid_meshes():
    for V, F in (gallery.tetrahedron(), gallery.icosphere(2), gallery.bumpy_sphere(2)):
        rep = validate(V, F)
        assert rep.valid, rep.format()
        assert rep.euler_characteristic == 2 and rep.genus == 0 and rep.n_components == 1
        assert rep.n_boundary_edges == 0 and rep.inward is False
        assert rep.n_edges == 3 * len(F) // 2
    rep = validate(V, F[:, ::-1])
    assert rep.valid and rep.inward is True
    assert "inward" in rep.format()


def test_genus_is_counted():
    # a torus with more handles: glue two tori? simpler: the genus of a torus is 1 at any resolution
    for nm in (12, 30):
        rep = validate(*gallery.torus(n_major=nm, n_minor=8))
        assert rep.genus == 1 and rep.euler_characteristic == 0


def test_near_degenerate_but_valid_faces_are_accepted():
    # LaPy rejects triangles with area below an absolute 1e-8; scale must not matter here.
    V, F = gallery.icosphere(2)
    rep = validate(V * 1e-6, F)
    assert rep.valid
    m = sphere_map(V * 1e-6, F)
    assert m.distortion()["flipped"] == 0


def test_exception_hierarchy():
    assert issubclass(conformap.MeshReadError, conformap.ConformapError)
    assert issubclass(conformap.SolverError, RuntimeError)
    assert issubclass(conformap.MissingDependencyError, ImportError)


@pytest.mark.parametrize("dtype", [bool, complex, str])
def test_coordinates_that_are_not_real_numbers_are_named(dtype):
    # numpy would have taken booleans as 0/1 and dropped imaginary parts (with only a warning)
    V, F = gallery.octahedron()
    rep = validate(V.astype(dtype), F)
    assert not rep.valid and "vertices should be real numbers" in rep.problems[0].message
    assert validate(V.astype(np.float32), F).valid and validate(V.tolist(), F).valid


def test_holes_are_listed_by_size():
    V, F = gallery.icosphere(2)
    fans = [np.flatnonzero(np.any(F == v, axis=1)) for v in (0, 40)]  # a 5-fan and a 6-fan, far apart
    rep = validate(V, np.delete(F, np.concatenate(fans), axis=0))
    (p,) = [p for p in rep.problems if p.error is NotClosedError]
    sizes = sorted((len(f) for f in fans), reverse=True)
    assert rep.n_boundary_loops == 2 and f"largest first: [{sizes[0]}, {sizes[1]}]" in p.message
