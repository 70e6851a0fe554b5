"""Measures of how far a map to the sphere is from bijective and conformal.

All functions take plain arrays: the input surface ``V``, its image ``S`` on the
unit sphere (same vertex order) and the faces ``F`` oriented as the map used them.
"""

from __future__ import annotations

import numpy as np

from conformap._numeric import cross_rows, dot_rows
from conformap.backend import resolve_backend
from conformap.mesh.geometry import (
    corner_products,
    face_areas,
    orientation,
    planar_orientation,
    unit_scale,
    vertex_areas,
)

__all__ = [
    "vertex_distortion",
    "corner_angles",
    "solid_angles",
    "degree",
    "coverage",
    "flipped_faces",
    "angle_distortion",
    "log_area_ratio",
    "length_error",
    "distortion_summary",
    "planar_areas",
    "winding_number",
    "planar_summary",
]


def corner_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Interior angle at every corner of every triangle.

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    A : (m, 3) float array, radians; ``A[f, k]`` is the angle at ``F[f, k]``.
        Rows of a non-degenerate triangle sum to pi.
    """
    dot, cross = corner_products(V, F)
    return np.arctan2(cross, dot)


def solid_angles(S: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed area of each spherical triangle (its solid angle seen from the centre).

    Uses Van Oosterom and Strackee's formula
    ``tan(omega / 2) = det(a, b, c) / (1 + a.b + b.c + c.a)`` for unit vectors.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    F : (m, 3) int array

    Returns
    -------
    omega : (m,) float array in (-2 pi, 2 pi); positive for a triangle that keeps its
        orientation (counter-clockwise seen from outside the sphere).

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.octahedron()
    >>> print(f"{solid_angles(V, F).sum() / (4 * np.pi):.6f}")
    1.000000
    """
    S = np.asarray(S, dtype=float)
    F = np.asarray(F)
    kernels = resolve_backend().faces(len(F))
    if kernels is not None:
        out = np.empty(len(F))
        kernels.solid_angles(np.ascontiguousarray(S), np.ascontiguousarray(F), out)
        return out
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    # det(a, b, c) = a . ((b - a) x (c - a)); the edge differences are exact for nearby
    # points, so tiny triangles (crowded regions) keep their sign where a . (b x c) loses it.
    det = dot_rows(a, cross_rows(b - a, c - a))
    den = 1.0 + dot_rows(a, b) + dot_rows(b, c) + dot_rows(c, a)
    return 2.0 * np.arctan2(det, den)


def degree(S: np.ndarray, F: np.ndarray) -> float:
    """Degree of the map: total signed spherical area over ``4 pi``.

    +1 for an orientation-preserving cover of the sphere, -1 for a mirror image;
    close to an integer for any closed mesh.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    F : (m, 3) int array

    Returns
    -------
    d : float
    """
    return float(solid_angles(S, F).sum() / (4.0 * np.pi))


def flipped_faces(S: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Indices of flipped triangles: those whose exact :func:`~conformap.mesh.geometry.orientation` is not positive.

    A triangle whose three points lie on a great circle (its chord triangle through the centre)
    or that collapsed counts as flipped.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    F : (m, 3) int array

    Returns
    -------
    idx : (k,) int array
    """
    return np.flatnonzero(orientation(S, F) <= 0)


def angle_distortion(V: np.ndarray, S: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Per-corner angle error in degrees between each input triangle and its chord triangle on the sphere.

    Parameters
    ----------
    V : (n, 3) float array, the input surface
    S : (n, 3) float array, its image on the sphere
    F : (m, 3) int array

    Returns
    -------
    err : (m, 3) float array, ``|angle_S - angle_V|`` in degrees
    """
    return np.degrees(np.abs(corner_angles(S, F) - corner_angles(V, F)))


def log_area_ratio(V: np.ndarray, S: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Natural log of each triangle's share of the sphere's area over its share of the input's.

    Both areas are of flat triangles, each normalised by its mesh's total, so the
    measure ignores the global scale: 0 means the map keeps the triangle's share of area.

    Parameters
    ----------
    V : (n, 3) float array
    S : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    r : (m,) float array; ``-inf`` where the image triangle has collapsed
    """
    return _share_ratio(face_areas(V, F), face_areas(S, F), np.log)


def _share_ratio(a_in: np.ndarray, a_out: np.ndarray, log) -> np.ndarray:
    """``log`` of each element's share of ``a_out``'s total over its share of ``a_in``'s (``-inf`` for 0)."""
    with np.errstate(divide="ignore"):
        return log(a_out / a_out.sum()) - log(a_in / a_in.sum())


def vertex_distortion(V: np.ndarray, S: np.ndarray, F: np.ndarray) -> dict[str, np.ndarray]:
    """Per-vertex distortion overlays, in the input's vertex order.

    ``areal``: ``log2`` of the vertex's share of the sphere's area over its share of the
    input's (barycentric vertex areas; the HCP convention for areal distortion); ``angle``: the
    mean corner-angle error (degrees) of the corners at the vertex.

    Parameters
    ----------
    V : (n, 3) float array
    S : (n, 3) float array
    F : (m, 3) int array

    Returns
    -------
    overlays : dict with ``"areal"`` and ``"angle"``, (n,) float arrays

    Examples
    --------
    >>> from conformap import gallery
    >>> S, F = gallery.icosphere(2)
    >>> d = vertex_distortion(S, S, F)
    >>> float(abs(d["areal"]).max()), float(d["angle"].max())
    (0.0, 0.0)
    """
    V = unit_scale(V)
    areal = _share_ratio(vertex_areas(V, F), vertex_areas(S, F), np.log2)
    corners = np.bincount(np.asarray(F).ravel(), minlength=len(V))
    angle = np.bincount(np.asarray(F).ravel(), angle_distortion(V, S, F).ravel(), len(V)) / np.maximum(corners, 1)
    return {"areal": areal, "angle": angle}


def coverage(omega: np.ndarray, flipped: np.ndarray) -> tuple[float, float]:
    """The share of the sphere the map covers and the share taken by flipped triangles.

    The figures a neuroimaging pipeline gates a sphere on. A continuous map of a closed surface
    with nonzero degree covers every point of the sphere (each is hit ``|degree|`` times more
    positively than negatively), so the share covered is exactly 1 then; for degree 0 it is
    bounded above by the positively oriented area, which is returned.

    Parameters
    ----------
    omega : (m,) float array, the faces' :func:`solid_angles`
    flipped : (m,) bool array
        The flipped faces (``orientation(S, F) <= 0``, :func:`~conformap.mesh.geometry.orientation`).

    Returns
    -------
    covered : float in [0, 1]
    flipped_area : float, the flipped (and collapsed) triangles' area over ``4 pi``

    Examples
    --------
    >>> from conformap import gallery
    >>> V, F = gallery.octahedron()
    >>> coverage(solid_angles(V, F), orientation(V, F) <= 0)
    (1.0, 0.0)
    >>> mirror = F[:, ::-1]  # (a mirror image covers the sphere too, all of it flipped)
    >>> coverage(solid_angles(V, mirror), orientation(V, mirror) <= 0)
    (1.0, 1.0)
    """
    full = 4.0 * np.pi
    share = float(np.abs(omega[np.asarray(flipped, dtype=bool)]).sum() / full)
    if round(float(omega.sum() / full)) != 0:
        return 1.0, share
    return float(min(1.0, omega[omega > 0].sum() / full)), share


def distortion_summary(V: np.ndarray, S: np.ndarray, F: np.ndarray) -> dict:
    """All distortion figures the reports print, as plain floats.

    Parameters
    ----------
    V : (n, 3) float array
    S : (n, 3) float array on the unit sphere
    F : (m, 3) int array, oriented as the map used them

    Returns
    -------
    summary : dict
        ``degree``, ``flipped`` (count), ``flipped_area`` and ``sphere_covered`` (see
        :func:`coverage`), ``angle_mean``, ``angle_p99``, ``angle_max`` (degrees),
        ``log_area_mean_abs``, ``log_area_std_abs`` (the std of Choi's measure, whose mean is
        the mean), ``log_area_p99_abs``, ``length_error`` (:func:`length_error`),
        ``max_radius_error``.
    """
    omega = solid_angles(S, F)
    flipped = orientation(S, F) <= 0
    covered, flipped_area = coverage(omega, flipped)
    return {
        "degree": float(omega.sum() / (4.0 * np.pi)),
        "flipped": int(np.count_nonzero(flipped)),
        "flipped_area": flipped_area,
        "sphere_covered": covered,
        **_angle_and_area(V, S, F),
        "max_radius_error": float(np.abs(np.linalg.norm(S, axis=1) - 1.0).max()),
    }


def _angle_and_area(V: np.ndarray, P: np.ndarray, F: np.ndarray) -> dict:
    """The angle and area figures every summary reports, of the image ``P`` of the surface ``V``."""
    V = unit_scale(V)  # (scale-invariant figures; squares of 1e160 would overflow)
    # One pass of corner products a mesh gives both figures: the angles as angle_distortion's, the
    # areas from the cross products (twice each face's), where face_areas' gathers cost as much
    # again
    (dv, cv), (dp, cp) = corner_products(V, F), corner_products(P, F)
    ang = np.degrees(np.abs(np.arctan2(cp, dp) - np.arctan2(cv, dv)))
    la = np.abs(_share_ratio(cv[:, 0], cp[:, 0], np.log))
    return {
        "angle_mean": float(ang.mean()),
        "angle_p99": _p99(ang),
        "angle_max": float(ang.max()),
        "log_area_mean_abs": float(la.mean()),
        "log_area_std_abs": float(la.std()) if np.isfinite(la).all() else float("inf"),
        "log_area_p99_abs": _p99(la),
        "length_error": _length_error(dv, cv, dp, cp),
    }


def _length_error(dv, cv, dp, cp) -> float:
    """:func:`length_error` from the corner products of the surface and the image (no gathers).

    A corner's ``hypot(dot, cross)`` is the product of its two edges' lengths, ``|e_k| |e_k-1|`` at
    corner ``k``, so edge ``k``'s length is ``sqrt(c_k c_k+1 / c_k+2)``: its image's over its own
    follows from the corners' ratios alone.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        R = np.hypot(dp, cp) / np.hypot(dv, cv)
        ratio = np.sqrt(R * np.roll(R, -1, axis=1) / np.roll(R, -2, axis=1))
        scale = np.sqrt(cv[:, 0].sum() / cp[:, 0].sum())  # (to equal total area)
        err = np.abs(scale * ratio - 1.0)
    ok = np.isfinite(err)  # (edges of zero length on the surface or a collapsed image corner: left out)
    return float(err[ok].mean()) if ok.any() and np.isfinite(scale) else float("inf")


def length_error(V: np.ndarray, P: np.ndarray, F: np.ndarray) -> float:
    """The mean relative error of the edge lengths of the image ``P`` of ``V``, scaled to equal total area.

    FreeSurfer's "distance error" in spirit: each triangle edge's ``|s l_P / l_V - 1|`` with
    ``s = sqrt(area_V / area_P)``, averaged over the faces' edges (an inner edge counts once per
    face, like every other); edges of zero length on the input are left out.

    Parameters
    ----------
    V, P : (n, 3) float arrays
    F : (m, 3) int array

    Examples
    --------
    >>> import numpy as np
    >>> from conformap import gallery
    >>> V, F = gallery.icosphere(1)
    >>> round(length_error(V, 3 * V, F), 12), round(length_error(V, V * [1, 1, 2], F), 3)
    (0.0, 0.189)
    """
    (dv, cv), (dp, cp) = corner_products(unit_scale(V), F), corner_products(P, F)
    return _length_error(dv, cv, dp, cp)


def _p99(x: np.ndarray) -> float:
    """The 99th percentile of non-negative figures, ``inf`` where it falls between infinite ones
    (collapsed image triangles: numpy's interpolation computes ``inf - inf`` there, NaN and a warning)."""
    with np.errstate(invalid="ignore"):
        p = float(np.percentile(x, 99))
    return float("inf") if np.isnan(p) and not np.isnan(x).any() else p


def planar_areas(w: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Twice the signed area of each face of a planar map, positive counter-clockwise.

    Parameters
    ----------
    w : (n,) complex array, the map's points
    F : (m, 3) int array

    Returns
    -------
    a2 : (m,) float array

    Examples
    --------
    >>> import numpy as np
    >>> planar_areas(np.array([0, 1, 1j]), np.array([[0, 1, 2], [0, 2, 1]])).tolist()
    [1.0, -1.0]
    """
    w = np.asarray(w, dtype=complex)
    a, b, c = (w[F[:, k]] for k in range(3))
    return ((b - a).conjugate() * (c - a)).imag


def winding_number(w: np.ndarray, loop: np.ndarray, c: complex) -> float:
    """How many times the closed polygon ``w[loop]`` winds counter-clockwise around ``c``."""
    z = w[loop] - c
    return float(np.angle(np.roll(z, -1) / z).sum() / (2.0 * np.pi))


def planar_summary(V: np.ndarray, w: np.ndarray, F: np.ndarray, loop: np.ndarray, circle: bool = False) -> dict:
    """The distortion figures of a planar map (:func:`conformap.disk_map`), as :func:`distortion_summary`'s.

    Parameters
    ----------
    V : (n, 3) float array
    w : (n,) complex array, the map
    F : (m, 3) int array, oriented as the map used them
    loop : (k,) int array, the boundary loop in its faces' direction
    circle : bool
        The boundary belongs on the unit circle: ``max_radius_error`` is reported.

    Returns
    -------
    summary : dict
        ``degree`` (the boundary's winding number around a point inside the image: +1 for a map
        that keeps orientation), ``flipped`` (faces with signed area <= 0), ``flipped_area``
        (their share of the image's unsigned area), ``angle_mean``, ``angle_p99``, ``angle_max``
        (degrees), ``log_area_mean_abs``, ``log_area_p99_abs`` and, with ``circle``,
        ``max_radius_error``.
    """
    a2 = planar_areas(w, F)
    bad = planar_orientation(w, F) <= 0
    inside = w[F[int(np.argmax(a2))]].mean()  # (the largest positive triangle's centroid lies inside)
    out = {
        "degree": winding_number(w, loop, inside),
        "flipped": int(np.count_nonzero(bad)),
        "flipped_area": float(np.abs(a2[bad]).sum() / np.abs(a2).sum()),
        **_angle_and_area(V, np.stack([w.real, w.imag, np.zeros(len(w))], axis=1), F),
    }
    if circle:
        out["max_radius_error"] = float(np.abs(np.abs(w[loop]) - 1.0).max())
    return out
