"""Texture a surface in one call: its map (sphere or disk) and texture coordinates, as ``conformap texture``.

On top of the pipeline (:mod:`conformap.maps.sphere`, :mod:`conformap.maps.disk`) and the texture stage
(:mod:`conformap.texture`), which knows nothing of how the map was made.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from conformap.mesh.checks import as_mesh_arrays
from conformap.mesh.prepare import boundary_loop_count
from conformap.texture import UVMesh, affine_uv, texture_coordinates

__all__ = ["texture_mesh"]


def texture_mesh(
    V: Any,
    F: Any,
    *,
    up: str = "z",
    uv_scale: float | tuple[float, float] = 1.0,
    uv_rotate: float = 0.0,
    uv_shift: tuple[float, float] = (0.0, 0.0),
    **map_options: Any,
) -> UVMesh:
    """Map a surface and give it texture coordinates, in one call: what ``conformap texture`` computes.

    A closed surface is mapped to the sphere with its north pole at the highest vertex along ``up``
    (unless ``north`` or ``north_point`` is given) and its longitude and latitude become ``u`` and
    ``v`` (:func:`conformap.texture.texture_coordinates`); a surface with one boundary loop is mapped to the disk and
    the disk gives ``u`` and ``v`` (no vertex split). Then the affine change (:func:`conformap.texture.affine_uv`).

    Parameters
    ----------
    V : (n, 3) float array
    F : (m, 3) int array
    up : {"x", "y", "z"}
        The model's up axis, for the default pole.
    uv_scale, uv_rotate, uv_shift
        See :func:`conformap.texture.affine_uv`.
    **map_options
        For the map: :func:`conformap.sphere_map`'s (``quality=``, ``north=``, ...) or, for a disk,
        :func:`conformap.disk_map`'s.

    Returns
    -------
    UVMesh
        ``V``, ``F``, ``UV`` and ``vertex_map`` (the input vertex of each output vertex); write it with
        :func:`conformap.export_textured`, look at it with :func:`conformap.render_mesh`.

    Examples
    --------
    >>> import numpy as np
    >>> import conformap
    >>> V, F = conformap.gallery.bumpy_sphere(3)
    >>> t = conformap.texture_mesh(V, F, quality="fast", uv_scale=2)
    >>> t.F.shape == F.shape, bool(np.array_equal(t.V, V[t.vertex_map])), bool(t.u_span().max() <= 1.0)
    (True, True, True)
    """
    V, F = as_mesh_arrays(V, F)
    if boundary_loop_count(F) == 1:
        from conformap.maps.disk import disk_map

        t = UVMesh(V, F, disk_map(V, F, **map_options).uv, np.arange(len(V)))
    else:
        from conformap.maps.sphere import sphere_map

        if "north" not in map_options and "north_point" not in map_options:
            map_options["north"] = int(np.argmax(V[:, "xyz".index(up)]))
        t = texture_coordinates(V, F, sphere_map(V, F, **map_options).S)
    t.UV = affine_uv(t.UV, scale=uv_scale, rotate=uv_rotate, shift=uv_shift)
    return t
