"""Moebius transformations: the conformal maps of the sphere onto itself.

A Moebius transformation ``z -> (a z + b) / (c z + d)`` is stored as its 2 x 2
complex matrix ``M = [[a, b], [c, d]]`` (``det M != 0``); composing maps is
multiplying matrices. Points of the sphere are carried in homogeneous
coordinates ``(p : q)`` of the extended plane (``z = p / q``, the north pole is
``(1 : 0)``), so the poles and points near them need no special case and lose no
precision. The plane is identified with the sphere by the projection of
:func:`conformap.mesh.projection.inverse_stereographic`: 0 is the south pole, infinity the north.

Any map to the sphere composed with one of these is still conformal; choosing
one is how poles and normalisation are set (paper, section 4 and Figure 5)."""

from __future__ import annotations

import numpy as np

from conformap.mesh.projection import homogeneous_ratio as _ratio
from conformap.mesh.projection import homogeneous_to_sphere, sphere_to_homogeneous

#: A Moebius matrix whose determinant is below this (relative to its entries squared) is singular.
SINGULAR_DET = 1e-300


#: How far from orthogonal a matrix given as a rotation may be.
ROTATION_ATOL = 1e-10


def _check(M: np.ndarray) -> np.ndarray:
    M = np.asarray(M, dtype=complex)
    if M.shape != (2, 2):
        raise ValueError(f"a Moebius matrix has shape (2, 2), shape is {M.shape}")
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    if abs(det) <= SINGULAR_DET * max(1.0, np.abs(M).max() ** 2):
        raise ValueError(f"Moebius matrix is singular (determinant {det})")
    return M


def mobius_compose(*Ms: np.ndarray) -> np.ndarray:
    """The matrix of ``M1 o M2 o ...`` (``M2`` applied first), scaled to determinant 1.

    Parameters
    ----------
    *Ms : (2, 2) complex arrays

    Returns
    -------
    M : (2, 2) complex array

    Examples
    --------
    >>> import numpy as np
    >>> shift = np.array([[1, 2], [0, 1]])  # z + 2
    >>> double = np.array([[2, 0], [0, 1]])  # 2 z
    >>> complex(mobius_apply(mobius_compose(shift, double), 1.0))  # 2 * 1 + 2
    (4+0j)
    """
    out = np.eye(2, dtype=complex)
    for M in Ms:
        out = out @ _check(M)
    return out / np.sqrt(out[0, 0] * out[1, 1] - out[0, 1] * out[1, 0])


def mobius_inverse(M: np.ndarray) -> np.ndarray:
    """The inverse transformation.

    Parameters
    ----------
    M : (2, 2) complex array

    Returns
    -------
    M_inv : (2, 2) complex array, with ``mobius_compose(M, M_inv)`` the identity
    """
    M = _check(M)
    return np.array([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]])


def mobius_apply(M: np.ndarray, z: np.ndarray | complex) -> np.ndarray:
    """Apply a Moebius transformation to points of the extended plane.

    Parameters
    ----------
    M : (2, 2) complex array
    z : complex or (n,) complex array; ``np.inf`` stands for the point at infinity

    Returns
    -------
    w : complex array of the shape of ``z``; ``inf`` (complex) where the image is infinity
    """
    M = _check(M)
    z = np.asarray(z, dtype=complex)
    inf = np.isinf(z)
    zf = np.where(inf, 0, z)
    p = np.where(inf, M[0, 0], M[0, 0] * zf + M[0, 1])
    q = np.where(inf, M[1, 0], M[1, 0] * zf + M[1, 1])
    return _ratio(p, q)


def mobius_from_points(z: tuple, w: tuple) -> np.ndarray:
    """The unique Moebius transformation sending three distinct points to three distinct points.

    Parameters
    ----------
    z : 3 complex numbers (``np.inf`` allowed)
    w : 3 complex numbers (``np.inf`` allowed), the images of ``z`` in order

    Returns
    -------
    M : (2, 2) complex array with ``mobius_apply(M, z[k]) == w[k]``

    Examples
    --------
    >>> import numpy as np
    >>> M = mobius_from_points((1, 1j, -1), (0, 1, np.inf))
    >>> np.round(mobius_apply(M, np.array([1, 1j, -1])), 12).tolist()
    [0j, (1+0j), (inf+0j)]
    """

    def to_standard(p: tuple) -> np.ndarray:
        # The map sending p0 -> 0, p1 -> 1, p2 -> inf (the cross-ratio), with infinities handled.
        a, b, c = (complex(x) for x in p)
        ia, ib, ic = (np.isinf(x) for x in (a, b, c))
        if ia:
            return np.array([[0, b - c], [1, -c]])  # (b - c) / (z - c)
        if ib:
            return np.array([[1, -a], [1, -c]])  # (z - a) / (z - c)
        if ic:
            return np.array([[1, -a], [0, b - a]])  # (z - a) / (b - a)
        return np.array([[b - c, -a * (b - c)], [b - a, -c * (b - a)]])

    for name, p in (("z", z), ("w", w)):
        pts = [complex(x) for x in p]
        if len(pts) != 3:
            raise ValueError(f"{name} must hold 3 points, it holds {len(pts)}")
        for i in range(3):
            for j in range(i + 1, 3):
                same = (np.isinf(pts[i]) and np.isinf(pts[j])) or pts[i] == pts[j]
                if same:
                    raise ValueError(f"the three points of {name} must be distinct; {name}[{i}] == {name}[{j}]")
    return mobius_compose(mobius_inverse(to_standard(w)), to_standard(z))


def mobius_apply_sphere(M: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Apply a Moebius transformation to points on the unit sphere.

    Parameters
    ----------
    M : (2, 2) complex array
    S : (n, 3) float array of unit vectors

    Returns
    -------
    S2 : (n, 3) float array of unit vectors

    Examples
    --------
    >>> import numpy as np
    >>> M = np.array([[0, 1], [1, 0]])  # z -> 1/z swaps the poles
    >>> mobius_apply_sphere(M, np.array([[0.0, 0, 1], [0, 0, -1]])).round(12).tolist()
    [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]
    """
    M = _check(M)
    return homogeneous_to_sphere(sphere_to_homogeneous(S) @ M.T)


def rotation_mobius(R: np.ndarray) -> np.ndarray:
    """The Moebius matrix of a rotation of the sphere (an element of SU(2)).

    Parameters
    ----------
    R : (3, 3) float array, a proper rotation

    Returns
    -------
    M : (2, 2) complex array with ``mobius_apply_sphere(M, S) == S @ R.T``
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=ROTATION_ATOL) or np.linalg.det(R) < 0:
        raise ValueError("R must be a proper 3 x 3 rotation matrix")
    # The rotation's unit quaternion (w, a, b, c) as an element of SU(2), in closed form (25 us;
    # three points sent to their images by mobius_from_points took 250): the conjugate of the
    # physicists' w - i (a, b, c).sigma, since the sphere's x + iy is 2 p conj(q) here.
    w, a, b, c = _quaternion(R)
    return np.array([[w + 1j * c, 1j * a - b], [1j * a + b, w - 1j * c]])


def _quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, a, b, c)`` of a rotation matrix, from its largest component (Shepperd)."""
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    k = int(np.argmax([trace, R[0, 0], R[1, 1], R[2, 2]]))
    q = np.empty(4)
    if k == 0:
        q[0] = 0.5 * np.sqrt(1.0 + trace)
        f = 0.25 / q[0]
        q[1:] = (R[2, 1] - R[1, 2]) * f, (R[0, 2] - R[2, 0]) * f, (R[1, 0] - R[0, 1]) * f
        return q
    i = k - 1
    j, m = (i + 1) % 3, (i + 2) % 3
    r = 0.5 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[m, m])
    f = 0.25 / r
    q[0], q[1 + i], q[1 + j], q[1 + m] = (R[m, j] - R[j, m]) * f, r, (R[j, i] + R[i, j]) * f, (R[m, i] + R[i, m]) * f
    return q


def boost(S: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The Moebius map that pushes the sphere towards ``v / |v|`` with rapidity ``|v|``, applied to ``S``.

    Every Moebius map is a rotation after such a boost (a Lorentz boost of the light cone
    ``(1, p)``): ``p -> (p + ((cosh s - 1)(u.p) + sinh s) u) / (cosh s + sinh s (u.p))``
    for ``v = s u``, ``-u`` and ``u`` fixed. In these coordinates the search for the best
    gauge runs straight from 0, where the plane's ``e^t z + b`` bends into a long valley.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors
    v : (3,) float array

    Returns
    -------
    (n, 3) float array of unit vectors, the same map as ``mobius_apply_sphere(boost_mobius(v), S)``

    Examples
    --------
    >>> import numpy as np
    >>> S = np.array([[1.0, 0, 0], [0, 0, 1], [0, 0, -1]])
    >>> boost(S, np.array([0.0, 0, np.log(3)])).round(12).tolist()  # both poles stay
    [[0.6, 0.0, 0.8], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
    """
    S = np.asarray(S, dtype=float)
    s = float(np.linalg.norm(v))
    if s == 0:
        return S.copy()
    u = np.asarray(v, dtype=float) / s
    up = S @ u
    Q = S + ((np.cosh(s) - 1.0) * up + np.sinh(s))[:, None] * u
    Q /= (np.cosh(s) + np.sinh(s) * up)[:, None]
    return Q / np.linalg.norm(Q, axis=1, keepdims=True)


def boost_mobius(v: np.ndarray) -> np.ndarray:
    """The (2, 2) Moebius matrix of :func:`boost`: a dilation ``e^|v|`` in the chart with ``v`` at infinity."""
    s = float(np.linalg.norm(v))
    if s == 0:
        return np.eye(2, dtype=complex)
    # exp(s/2 u.sigma) in this module's convention (see rotation_mobius), in closed form: 13 us
    # where composing the dilation with two rotations took 600 (the gauge's search composes one a step)
    u = np.asarray(v, dtype=float) / s
    c, h = np.cosh(0.5 * s), np.sinh(0.5 * s)
    return np.array([[c + h * u[2], h * complex(u[0], u[1])], [h * complex(u[0], -u[1]), c - h * u[2]]])


def best_rotation(S: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """The rotation ``R`` minimising ``sum w |S R^T - target|^2`` (Kabsch).

    Parameters
    ----------
    S, target : (n, 3) float arrays
    weights : (n,) float array, optional

    Returns
    -------
    R : (3, 3) float array, a proper rotation; apply as ``S @ R.T``

    Examples
    --------
    >>> from conformap import gallery
    >>> S, _ = gallery.icosphere(1)
    >>> c, s = np.cos(0.3), np.sin(0.3)
    >>> R0 = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> bool(np.allclose(best_rotation(S, S @ R0.T), R0))
    True
    """
    w = np.ones(len(S)) if weights is None else np.asarray(weights, dtype=float)
    U, _, Wt = np.linalg.svd((np.asarray(target) * w[:, None]).T @ np.asarray(S))
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Wt))]) @ Wt
