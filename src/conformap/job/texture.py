"""``conformap texture``'s and ``flatten``'s jobs: a textured mesh, and the flat map's figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from conformap import texture as tx
from conformap._exceptions import MeshWriteError, OptionError
from conformap.io import FORMATS, write_mesh
from conformap.io.outputs import OutputSet
from conformap.job.common import (
    PHOTO,
    FlattenJob,
    Progress,
    SurfaceJob,
    TextureJob,
    _say,
    check_output_path,
    load_density,
    load_scalars,
    map_options,
    map_report,
    read_surface,
    sphere_or_disk,
)
from conformap.maps.disk import DiskMap
from conformap.maps.sphere import SphereMap, SphereMapper
from conformap.mesh.projection import front_axis


def resolved_up(job: TextureJob | FlattenJob, mf) -> tuple[str, str]:
    """The job's up axis for a file read (``auto`` or not given: by its format or its shape) and why."""
    from conformap.render import up_axis

    return up_axis(job.up or "auto", mf.format, mf.V)


def pole_map(job: SurfaceJob, V, F, progress: Progress = None, up: str = "z") -> SphereMap | DiskMap:
    """The job's map: on the sphere, its poles at vertices (default: :func:`upright_poles`), or (its
    target) the disk or plane."""
    density = load_density(job, len(V))
    return sphere_or_disk(job, V, F, progress, pole_default=lambda: upright_poles(V, up), density=density)


def upright_poles(V, up: str) -> dict[str, int]:
    """The default poles of a texture: the north at the highest vertex along ``up``, the prime
    meridian (the image's seam, ``u = 0``) at the vertex farthest towards the back, so that the
    image stands up with its middle to the front (:func:`conformap.mesh.projection.front_axis`),
    as the front view and glTF's viewers show it."""
    V = np.asarray(V, dtype=float)
    north = int(np.argmax(V[:, "xyz".index(up)]))
    back = int(np.argmin(V @ front_axis(up)))
    return {"north": north} if back == north else {"north": north, "meridian": back}


def choose_image(job: TextureJob, square: bool = False, loaded: np.ndarray | None = None):
    """The job's texture image and its name; ``square``: for texture coordinates of equal scale in u
    and v (a disk map's), whose checkerboard then has square cells; ``loaded``: the image already read."""
    if job.image:
        return (tx.load_image(job.image) if loaded is None else loaded), str(job.image)
    if job.grid:
        return tx.grid_texture(), "grid"
    if job.checker:
        return tx.checkerboard(squares=(16, 16) if square else (16, 8)), "checkerboard"
    return tx.photo_texture(), PHOTO


def textured(V, F, m: SphereMap | DiskMap, job: TextureJob) -> tuple[tx.UVMesh, dict[str, Any]]:
    """Texture coordinates of the map, with the job's affine change, and their report.

    A sphere map's are in the job's layout (split at its seams); a disk or plane map's come
    straight from it, no vertex split.
    """
    if isinstance(m, DiskMap):
        if job.layout != "latlong":
            raise OptionError(f"--layout {job.layout} lays out a sphere: this map is a {m.target}'s")
        t = tx.UVMesh(np.asarray(V, dtype=float), np.asarray(F), m.uv, np.arange(len(V)))
    else:
        t = tx.texture_coordinates(V, F, m.S, layout=job.layout)
    t.UV = tx.affine_uv(t.UV, scale=job.uv_scale, rotate=job.uv_rotate, shift=tuple(job.uv_shift))
    return t, texture_report(t)


def in_layout(img: np.ndarray, t: tx.UVMesh) -> np.ndarray:
    """The job's (latitude/longitude) image redrawn in ``t``'s layout."""
    return tx.octahedral_image(img, t.border) if t.layout == "octahedral" else img


def texture_report(t: tx.UVMesh) -> dict[str, Any]:
    """The seam and pole figures of a textured mesh, for the map report."""
    return {
        "layout": t.layout,
        "output_vertices": int(len(t.V)),
        "seam_faces": t.seam_faces,
        "pole_faces": t.pole_faces,
        "pole_inside": t.pole_inside,
        "max_u_span": float(t.u_span().max()),
    }


#: The share of a surface's area that may be crowded past what its texture shows before a texture warns.
STARVED_SHARE = 0.1
#: A triangle is crowded where its share of the image is below this fraction of its share of the surface.
CROWDED = 1.0 / 25.0


def texel_starved_share(t: tx.UVMesh, shape: tuple[int, ...]) -> float:
    """The share of the surface's area in triangles the map crowds (their share of the image under
    :data:`CROWDED` of their share of the surface) to less than one texel of an image of ``shape``
    (rows, columns, ...): the texture cannot show them. (Small triangles of a fine mesh, not
    crowded, are not counted: the image is spread over them as evenly as over the rest.)"""
    uv = t.UV[t.F]
    a, b = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    image = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    P = np.asarray(t.V, dtype=float)[t.F]
    area = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    total, covered = float(area.sum()), float(image.sum())
    if total <= 0 or covered <= 0:
        return 0.0
    starved = (image * shape[0] * shape[1] < 1.0) & (image / covered < CROWDED * area / total)
    return float(area[starved].sum() / total)


def run_texture(job: TextureJob, progress: Progress = None) -> dict[str, Any]:
    """Run a :class:`TextureJob`: the textured files written, and the map's report."""
    from conformap.texture.export import TEXTURED_FORMATS, export_textured, textured_paths, uv_into_obj

    check_output_path(job.output, [job.input, job.image], TEXTURED_FORMATS)
    if job.keep_attributes and not (job.input.lower().endswith(".obj") and job.output.lower().endswith(".obj")):
        raise MeshWriteError("--keep-attributes writes into a copy of an OBJ input: give an .obj input and output")
    planned = OutputSet([job.input, job.image])  # (every file of the set, checked before any work)
    for path in textured_paths(job.output, copy=job.keep_attributes):
        planned.plan(path)
    _say(progress, "read")
    mf = read_surface(job)
    image = tx.load_image(job.image) if job.image else None  # (an unreadable image fails before the map)
    up, up_why = resolved_up(job, mf)
    m = pole_map(job, mf.V, mf.F, progress, up)
    img, name = choose_image(job, square=isinstance(m, DiskMap), loaded=image)
    _say(progress, "texture coordinates")
    t, trep = textured(mf.V, mf.F, m, job)
    img = in_layout(img, t)
    _say(progress, "write")
    keep = [p for p in (job.input, job.image) if p]
    if job.keep_attributes:
        files = uv_into_obj(job.input, job.output, t, img, keep=keep)
    else:
        files = export_textured(job.output, t, img, keep=keep, up=up)
    rep = map_report(m, mf.notes)
    starved = texel_starved_share(t, img.shape)
    if starved > STARVED_SHARE:
        rep["warnings"].append(
            f"the map crowds {100 * starved:.1f}% of the surface's area to less than one texel of the "
            f"{img.shape[1]}x{img.shape[0]} image a triangle: the texture cannot show it there "
            "(a larger image, or --normalize area)"
        )
    if Path(job.output).suffix.lower() in (".glb", ".gltf") and up != "y":
        rep["notes"].append(f"glTF is +Y up: the surface's +{up} is written as +Y and its front as +Z")
    rep.update(texture=name, **trep, output=[str(f) for f in files], up=up, up_reason=up_why)
    return rep


# --- flatten -------------------------------------------------------------------------------------


def run_flatten(job: FlattenJob, progress: Progress = None) -> dict[str, Any]:
    """Run a :class:`FlattenJob`: the three-panel image (and the flat mesh) written, and the map's report."""
    from conformap.texture.export import vertex_map_path

    check_output_path(job.output, [job.input, job.overlay], (".png",))
    if job.mesh:
        check_output_path(job.mesh, [job.input, job.overlay], tuple(FORMATS))
    with OutputSet([job.input, job.overlay]) as outs:
        png = outs.plan(job.output, "the figure")
        flat = None if not job.mesh else (outs.plan(job.mesh, "the flat mesh"), outs.plan(vertex_map_path(job.mesh)))
        rep = _flatten(job, progress, outs, png, flat)
        outs.commit()
    return rep


def _flatten(job: FlattenJob, progress: Progress, outs: OutputSet, png: Path, flat: tuple | None) -> dict[str, Any]:
    """:func:`run_flatten`'s work, its files staged in ``outs``."""
    from conformap.linalg.laplacian import mean_curvature
    from conformap.mesh.projection import up_rotation
    from conformap.render import flat_figure
    from conformap.texture.export import write_vertex_map
    from conformap.texture.flatten import flat_mesh, pole_rotation

    _say(progress, "read")
    mf = read_surface(job)
    n = len(mf.V)
    if job.turn_north is not None and not 0 <= job.turn_north < n:
        raise OptionError(f"--turn-north {job.turn_north}: the mesh has vertices 0 to {n - 1}")
    if job.overlay:
        values = load_scalars(job.overlay, n)
        name = job.name or Path(job.overlay).name
    else:
        values = mean_curvature(mf.V, mf.F)
        name = job.name or "mean curvature H"
    label = f"{name} ({job.units})" if job.units else name
    opts = map_options(job)
    m = SphereMapper(mf.V, mf.F, solver=opts.solver, progress=progress).map(options=opts, progress=progress)
    up, why = resolved_up(job, mf)
    R = up_rotation(up)  # (the views and the flat map see the surface and its sphere turned up to +z alike)
    V, S = mf.V @ R.T, m.S @ R.T
    S = S if job.turn_north is None else S @ pole_rotation(S, job.turn_north).T
    rep = map_report(m, mf.notes)
    rep.update(up=up, up_reason=why)
    written = []
    if flat:
        _say(progress, "flat mesh")
        fm = flat_mesh(mf.V, mf.F, S, job.projection)
        write_mesh(outs.path(flat[0]), fm.V, fm.F)
        written.append(str(flat[0]))
        if len(fm.V) != n:
            write_vertex_map(outs.path(flat[0]), fm.vertex_map)
            written.append(str(flat[1]))
        rep["flat_mesh"] = {"vertices": int(len(fm.V)), "faces": int(len(fm.F)), "dropped_faces": len(mf.F) - len(fm.F)}
    _say(progress, "render")
    lateral = (-90.0, 0.0) if V[:, 0].mean() < 0 else (90.0, 0.0)  # a left hemisphere's outside faces -x
    flat_figure(
        V,
        mf.F,
        S,
        values,
        projection=job.projection,
        label=label,
        views=[lateral],
        size=tuple(job.size),
        title=Path(job.input).name,
        path=outs.path(png),
    )
    written.insert(0, str(png))
    finite = values[np.isfinite(values)]
    rep.update(
        output=written,
        projection=job.projection,
        turn_north=job.turn_north,
        overlay=label,
        overlay_range=[float(finite.min()), float(finite.max())] if finite.size else None,
    )
    return rep
