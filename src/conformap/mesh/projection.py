"""Projections between the plane, the unit sphere and spherical coordinates (paper section 3.4).

One module for every change of coordinates the stages share, so none hand-rolls its own:

* :func:`inverse_stereographic`: plane -> sphere, ``0`` to the south pole, ``inf`` to the north;
* :func:`sphere_to_plane`: its inverse, exact near both poles (through homogeneous coordinates);
* :func:`sphere_to_homogeneous` / :func:`homogeneous_to_sphere`: the homogeneous form ``(p : q)``
  that Moebius transformations act on;
* :func:`spherical_coordinates`: longitude and latitude.

Examples
--------
>>> import numpy as np
>>> S = inverse_stereographic(np.array([0.5 + 0.25j, -2j]))
>>> bool(np.allclose(sphere_to_plane(S), [0.5 + 0.25j, -2j]))
True
"""

from __future__ import annotations

import numpy as np

from conformap._numeric import weighted_median

__all__ = [
    "inverse_stereographic",
    "sphere_to_plane",
    "normalize_planar",
    "sphere_to_homogeneous",
    "homogeneous_to_sphere",
    "spherical_coordinates",
    "homogeneous_ratio",
    "rotation_to_south",
    "HALF_TURN",
]


def inverse_stereographic(z: np.ndarray) -> np.ndarray:
    """Send points of the plane to the unit sphere (paper section 3.4).

    ``x + iy -> (2x, 2y, r^2 - 1) / (1 + r^2)``: 0 goes to the south pole, infinity
    to the north pole, the unit circle to the equator.

    Parameters
    ----------
    z : (n,) complex array

    Returns
    -------
    S : (n, 3) float array of unit vectors

    Examples
    --------
    >>> import numpy as np
    >>> inverse_stereographic(np.array([0, 1, 1j])).round(12).tolist()
    [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    """
    z = np.asarray(z, dtype=complex)
    x, y = z.real, z.imag
    r2 = x * x + y * y
    S = np.stack([2 * x, 2 * y, r2 - 1.0], axis=1) / (1.0 + r2)[:, None]
    # One more normalisation takes the radius error from a few ulps to at most one.
    return S / np.linalg.norm(S, axis=1, keepdims=True)


def homogeneous_ratio(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``p / q`` for homogeneous coordinates, complex ``inf`` where ``q == 0``.

    Parameters
    ----------
    p, q : complex arrays of one shape

    Returns
    -------
    z : complex array of that shape
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q == 0, complex(np.inf, 0), p / np.where(q == 0, 1, q))


def sphere_to_homogeneous(S: np.ndarray) -> np.ndarray:
    """Homogeneous plane coordinates ``(p, q)`` of points on the unit sphere.

    ``p / q = (x + iy) / (1 - z)`` is the stereographic projection from the north
    pole; of its two equivalent forms the one with the larger denominator is used,
    so both poles are exact.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors

    Returns
    -------
    H : (n, 2) complex array
    """
    S = np.asarray(S, dtype=float)
    x, y, z = S[:, 0], S[:, 1], S[:, 2]
    south = z <= 0
    # (x + iy) / (1 - z) == (1 + z) / (x - iy) on the sphere
    p = np.where(south, x + 1j * y, 1 + z)
    q = np.where(south, 1 - z, x - 1j * y)
    return np.stack([p, q], axis=1)


def homogeneous_to_sphere(H: np.ndarray) -> np.ndarray:
    """Points of the unit sphere from homogeneous plane coordinates (inverse of :func:`sphere_to_homogeneous`).

    Parameters
    ----------
    H : (n, 2) complex array, no row all zero

    Returns
    -------
    S : (n, 3) float array of unit vectors
    """
    H = np.ascontiguousarray(H, dtype=complex)
    R = H.view(float).reshape(len(H), 4)  # Re p, Im p, Re q, Im q
    # Rescale by a power of two (exact) so that far-out points cannot overflow.
    _, e = np.frexp(np.abs(R).max(axis=1))
    pr, pi, qr, qi = np.ldexp(R, -e[:, None]).T
    pp, qq = pr * pr + pi * pi, qr * qr + qi * qi
    # p conj(q) = (pr qr + pi qi) + i (pi qr - pr qi)
    S = np.stack([2 * (pr * qr + pi * qi), 2 * (pi * qr - pr * qi), pp - qq], axis=1) / (pp + qq)[:, None]
    return S / np.linalg.norm(S, axis=1, keepdims=True)


def sphere_to_plane(S: np.ndarray) -> np.ndarray:
    """Stereographic coordinates of sphere points: ``(x + iy) / (1 - z)``, ``inf`` at the north pole.

    Computed through :func:`sphere_to_homogeneous`, so points near either pole keep
    full relative precision. Inverse of :func:`inverse_stereographic`.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors

    Returns
    -------
    z : (n,) complex array
    """
    p, q = sphere_to_homogeneous(S).T
    return homogeneous_ratio(p, q)


#: A half turn about the x axis: it swaps the poles, is its own inverse and transpose (read-only).
HALF_TURN = np.diag([1.0, -1.0, -1.0])
HALF_TURN.flags.writeable = False


def rotation_to_south(c: np.ndarray) -> np.ndarray:
    """A rotation taking the unit vector ``c`` to the south pole ``(0, 0, -1)`` (Rodrigues).

    Centring a chart on ``c``: the stereographic plane keeps full precision there.

    Parameters
    ----------
    c : (3,) float array, a unit vector

    Returns
    -------
    R : (3, 3) float array, a proper rotation with ``R @ c = (0, 0, -1)``

    Examples
    --------
    >>> import numpy as np
    >>> c = np.array([1.0, 2.0, 2.0]) / 3
    >>> (rotation_to_south(c) @ c).round(12).tolist()
    [0.0, 0.0, -1.0]
    """
    c = np.asarray(c, dtype=float)
    q = float(c[0] ** 2 + c[1] ** 2)
    if q == 0.0 and c[2] > 0:  # the north pole itself
        return HALF_TURN.copy()
    v = np.array([-c[1], c[0], 0.0])  # c x (0, 0, -1)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    # 1 + c . (0, 0, -1) = 1 - c_z cancels near the north pole: (c_x^2 + c_y^2) / (1 + c_z) there
    # (c 1e-4 from the north: R was orthogonal to 1e-8 only; now to 1e-16 up to the pole itself)
    return np.eye(3) + K + K @ K / (q / (1.0 + c[2]) if c[2] > 0 else 1.0 - c[2])


def spherical_coordinates(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Longitude and latitude of points on the unit sphere.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors

    Returns
    -------
    lon : (n,) float array, radians in (-pi, pi], ``atan2(y, x)``
    lat : (n,) float array, radians in [-pi/2, pi/2], ``asin(z)``; +pi/2 at the north pole

    Examples
    --------
    >>> import numpy as np
    >>> lon, lat = spherical_coordinates(np.array([[0.0, 1, 0], [0, 0, 1]]))
    >>> np.degrees(lon).round(6).tolist(), np.degrees(lat).round(6).tolist()
    ([90.0, 0.0], [0.0, 90.0])
    """
    S = np.asarray(S, dtype=float)
    lon = np.arctan2(S[:, 1], S[:, 0])
    lat = np.arcsin(np.clip(S[:, 2], -1.0, 1.0))
    return lon, lat


def normalize_planar(z: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, complex, float]:
    """Translate and scale planar coordinates so half the weight lies inside the unit circle.

    Parameters
    ----------
    z : (n,) complex array
    weights : (n,) positive float array (vertex areas)

    Returns
    -------
    z_norm : (n,) complex array, ``(z - c) / s``
    c : complex, the weighted mean of ``z``
    s : float, the weighted median of ``|z - c|``
    """
    w = np.asarray(weights, dtype=float)
    c = complex(np.sum(w * z) / np.sum(w))
    s = weighted_median(np.abs(z - c), w)
    return (z - c) / s, c, s


def up_rotation(up: str) -> np.ndarray:
    """The rotation (3, 3) that turns axis ``up`` to +z, as the views expect, with the model's front to the camera.

    For ``"y"``, a quarter turn about x: +y goes to +z and +z (a y-up model's front, glTF's) to -y,
    where the front view looks from. For ``"x"``: +x to +z, +z to -x.

    Examples
    --------
    >>> R = up_rotation("y")
    >>> (R @ [0, 1, 0]).tolist(), (R @ [0, 0, 1]).tolist(), round(float(np.linalg.det(R)), 12)
    ([0.0, 0.0, 1.0], [0.0, -1.0, 0.0], 1.0)
    """
    return {
        "z": np.eye(3),
        "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
        "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),
    }[up]


def gltf_rotation(up: str) -> np.ndarray:
    """The rotation (3, 3) from a model whose up axis is ``up`` to glTF's frame: +Y up, the front
    (the side :func:`up_rotation`'s front view shows) towards +Z, where a glTF viewer's camera is.

    Examples
    --------
    >>> (gltf_rotation("z") @ [0, 0, 1]).tolist(), (gltf_rotation("z") @ [0, -1, 0]).tolist()
    ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    >>> bool((gltf_rotation("y") == np.eye(3)).all())
    True
    """
    return up_rotation("y").T @ up_rotation(up)


def front_axis(up: str) -> np.ndarray:
    """The direction a model whose up axis is ``up`` faces: where :func:`up_rotation`'s front view looks
    from (``-y`` for z-up and x-up models, ``+z`` for y-up ones, glTF's).

    Examples
    --------
    >>> front_axis("z").tolist(), front_axis("y").tolist()
    ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0])
    """
    return up_rotation(up).T @ np.array([0.0, -1.0, 0.0])
