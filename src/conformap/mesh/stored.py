"""A sphere map as a file of single precision stores it, flip-free: :func:`stored_sphere`.

FreeSurfer, GIFTI and STL store float32 coordinates. A map's most crowded triangles can be far
smaller than float32's spacing near a point of the sphere (about ``6e-8`` of the radius), and
rounding folds them. Near a pole the two coordinates across the pole are small numbers, stored
with float32's relative precision, and the third rounds alike for neighbouring points: the
crowded region turned to the nearest pole keeps its triangles. So the stored map is the map
turned (a rotation: every angle and area the same) so the centre of the triangles rounding
folded sits on the pole nearest it, where that folds fewer of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from conformap.mesh.geometry import orientation
from conformap.mesh.projection import rotation_to_south

#: The formats whose files hold float32 coordinates (the rest hold doubles or exact text).
SINGLE_PRECISION = ("freesurfer", "gifti", "stl")


@dataclass(frozen=True)
class StoredSphere:
    """What a file of one precision stores for a sphere map.

    Attributes
    ----------
    P : (n, 3) float array
        The stored coordinates (their exact values, as float64).
    rotation : (3, 3) float array or None
        The rotation applied to the map before rounding (None: none was needed).
    flipped : int
        Triangles the stored coordinates fold or collapse (by the exact orientation test).
    folded_by_rounding : int
        Triangles the unturned map's rounding folded.
    """

    P: np.ndarray
    rotation: np.ndarray | None
    flipped: int
    folded_by_rounding: int

    @property
    def turned_degrees(self) -> float:
        """The angle of :attr:`rotation` in degrees (0 without one)."""
        if self.rotation is None:
            return 0.0
        return float(np.degrees(np.arccos(np.clip((np.trace(self.rotation) - 1.0) / 2.0, -1.0, 1.0))))


def stored_sphere(
    S: np.ndarray, F: np.ndarray, radius: float = 1.0, dtype=np.float32, turn: bool = True
) -> StoredSphere:
    """``radius * S`` rounded to ``dtype``, turned first where rounding would fold triangles.

    Parameters
    ----------
    S : (n, 3) float array of unit vectors, a map with no flipped triangle
    F : (m, 3) int array
    radius : float
    dtype : numpy dtype
        What the file stores (``np.float64``: nothing is rounded).
    turn : bool
        Whether the map may be turned (False where its poles were chosen).

    Examples
    --------
    A map crowded near a point off the poles: float32 folds its tiny triangles there, and the
    map turned to put them on the pole keeps them.

    >>> import numpy as np
    >>> from conformap import gallery
    >>> from conformap.mesh.projection import inverse_stereographic, sphere_to_plane
    >>> S, F = gallery.icosphere(3)
    >>> w = sphere_to_plane(S)
    >>> top = np.isinf(w)  # (the vertex on the north pole stays there)
    >>> T = inverse_stereographic(np.where(top, 0, w) * 1e-7)  # (the rest crowded at the south pole)
    >>> T[top] = [0, 0, 1]
    >>> c = np.radians(30.0)  # (and turned 30 degrees away from it)
    >>> T = T @ np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]]).T
    >>> s = stored_sphere(T, F)
    >>> s.folded_by_rounding > 0, s.flipped, round(s.turned_degrees)
    (True, 0, 30)
    """
    S = np.asarray(S, dtype=float)
    P = (radius * S).astype(dtype).astype(float)
    folded = orientation(P, F) <= 0
    count = int(np.count_nonzero(folded))
    if count == 0 or not turn:
        return StoredSphere(P, None, count, count)
    centre = S[F[folded]].sum(axis=(0, 1))
    centre /= np.linalg.norm(centre)
    # (to the nearer pole: the least rotation taking -centre to the south takes centre to the north)
    R = rotation_to_south(-centre if centre[2] > 0 else centre)
    Q = (radius * (S @ R.T)).astype(dtype).astype(float)
    left = int(np.count_nonzero(orientation(Q, F) <= 0))
    if left >= count:
        return StoredSphere(P, None, count, count)
    return StoredSphere(Q, R, left, count)
