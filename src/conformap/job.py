"""Jobs on files: read a surface, prepare it, map it, write what was asked, return the report.

``conformap map``, ``texture`` and ``flatten`` and :mod:`conformap.batch` all run these: the command
line only turns its arguments into a job and prints the report, and a batch task calls the same
function in its worker. A job is plain data (a frozen dataclass); its function returns the report
as JSON-ready values and raises a :class:`~conformap.ConformapError` for bad input, before any
output is written where the output itself is wrong.

Examples
--------
>>> import pathlib, tempfile
>>> from conformap import gallery, write_mesh
>>> from conformap.job import MapJob, run_map
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = write_mesh(d / "ball.obj", *gallery.icosphere(2))
>>> (report,) = run_map(MapJob(input=str(d / "ball.obj"), output=str(d / "sphere.obj"), options={"quality": "fast"}))
>>> report["distortion"]["flipped"], report["output"] == str(d / "sphere.obj")
(0, True)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from conformap import texture as tx
from conformap._exceptions import MeshReadError, MeshWriteError, OptionError
from conformap.io import FORMATS, output_format, read_mesh, write_mesh
from conformap.io.neuro import SPHERE_RADIUS
from conformap.io.outputs import OutputSet
from conformap.maps.disk import DiskMap
from conformap.maps.options import CLI_FIELDS, MapOptions
from conformap.maps.sphere import SphereMap, SphereMapper
from conformap.mesh.prepare import Piece

__all__ = [
    "SurfaceJob",
    "MapJob",
    "TextureJob",
    "FlattenJob",
    "run_map",
    "run_texture",
    "run_flatten",
    "map_report",
    "budget_warnings",
    "check_output_path",
]

#: The map options a disk or plane map takes (the rest place the sphere's puncture, poles and gauge).
DISK_FIELDS = ("quality", "refine_iterations")
#: Formats whose spheres have FreeSurfer's radius by default.
NEURO = ("freesurfer", "gifti")
#: The suffix each distortion overlay gets, by format (FreeSurfer morphometry has none).
OVERLAY_SUFFIXES = {"freesurfer": "", "gifti": ".shape.gii", "mgh": ".mgh", "npy": ".npy", "txt": ".txt"}
#: The default image's name in reports.
PHOTO = "photograph (Grace Hopper, from matplotlib's sample data)"

Progress = Callable[[str], None] | None


@dataclass(frozen=True, kw_only=True)
class SurfaceJob:
    """What every job reads and how it maps.

    Attributes
    ----------
    input : str
        The surface file (any format :func:`conformap.read_mesh` reads).
    options : mapping
        The :class:`~conformap.MapOptions` fields given (the others take their defaults).
    scene_mesh : str, optional
        glTF input: the one mesh of the scene to read.
    target : {"auto", "sphere", "disk", "plane"}
        ``auto``: the disk for a surface with one boundary loop, else the sphere.
    boundary : {"conformal", "arclength"}
        Disk maps: the boundary slides along the circle, or stays where arc length puts it.
    """

    input: str
    options: Mapping[str, Any] = field(default_factory=dict)
    scene_mesh: str | None = None
    target: str = "auto"
    boundary: str = "conformal"


@dataclass(frozen=True, kw_only=True)
class MapJob(SurfaceJob):
    """``conformap map``: the map written in the input's vertex order, with its report.

    ``fill_holes``: None (no), -1 (every hole) or the largest hole's edges; ``remove_handles``: the
    largest handle's size (a share of the bounding box's diagonal); ``component``: ``"largest"``,
    ``"all"`` or a piece's number as text; ``write_distortion``: a prefix for the per-vertex
    distortion overlays, in ``overlay_format``.
    """

    output: str | None = None
    format: str | None = None
    radius: float | None = None
    structure: str | None = None
    fill_holes: int | None = None
    remove_handles: float | None = None
    repair: bool = False
    component: str | None = None
    write_distortion: str | None = None
    overlay_format: str = "freesurfer"


@dataclass(frozen=True, kw_only=True)
class TextureJob(SurfaceJob):
    """``conformap texture``: texture coordinates from the map, written as glTF, OBJ + MTL + PNG or PLY.

    The image: ``image`` (a file), ``grid``, ``checker`` or the built-in photograph; ``uv_*``: the
    affine change of the texture coordinates; ``up``: the model's up axis (``auto`` by the format,
    None: ``up_default``'s axis where given, else ``auto``), whose highest vertex is the default
    north pole; ``keep_attributes``: write the coordinates into a copy of an OBJ input.
    """

    output: str
    image: str | None = None
    grid: bool = False
    checker: bool = False
    uv_scale: float = 1.0
    uv_rotate: float = 0.0
    uv_shift: tuple[float, float] = (0.0, 0.0)
    up: str | None = None
    up_default: tuple[str, str] | None = None
    keep_attributes: bool = False


@dataclass(frozen=True, kw_only=True)
class FlattenJob(SurfaceJob):
    """``conformap flatten``: the surface, its sphere and its flat map in one image (and the flat mesh).

    Coloured by ``overlay`` (a per-vertex file) or the input's mean curvature; ``pole`` turns a
    vertex to the flat map's north; ``mesh`` also writes the flat map as a mesh with z = 0.
    """

    output: str
    overlay: str | None = None
    name: str | None = None
    units: str | None = None
    projection: str = "latlong"
    pole: int | None = None
    mesh: str | None = None
    size: tuple[int, int] = (480, 420)
    up: str | None = None
    up_default: tuple[str, str] | None = ("z", "brains' RAS coordinates put superior at +z")


def _say(progress: Progress, stage: str) -> None:
    if progress is not None:
        progress(stage)


# --- the steps every job shares ------------------------------------------------------------------


def check_output_path(
    output: str | None, inputs: str | list[str | None], suffixes: tuple[str, ...] | None = None
) -> None:
    """Fail before any work if ``output`` has none of ``suffixes`` (if given), is one of the ``inputs``,
    a folder, read-only, or can't be written (:meth:`conformap.io.outputs.OutputSet.plan`)."""
    if output is None:
        return
    out = Path(output)
    if suffixes and out.suffix.lower() not in suffixes:
        raise MeshWriteError(f"{output}: unknown output format {out.suffix or '(none)'}; use {', '.join(suffixes)}")
    OutputSet([inputs] if isinstance(inputs, str) else inputs).plan(out)


def checked_output(output: str | None, input_path: str, forced: str | None = None) -> str | None:
    """The format ``output`` is written in (None without an output), after :func:`check_output_path`."""
    fmt = None if output is None else output_format(output, forced)
    check_output_path(output, input_path)
    return fmt


def read_surface(job: SurfaceJob):
    """The job's input mesh (:class:`~conformap.io.MeshFile`)."""
    return read_mesh(job.input, mesh=job.scene_mesh)


def map_options(job: SurfaceJob, north_default: Callable[[], int] | None = None) -> MapOptions:
    """The job's :class:`~conformap.MapOptions`; ``north_default`` gives the north pole where no pole was given."""
    values = dict(job.options)
    if north_default is not None and "north" not in values and "north_point" not in values:
        values["north"] = north_default()
    return MapOptions(**values)


def resolve_target(target: str, V, F) -> str:
    """``target`` with ``auto`` resolved for a mesh: the disk for one boundary loop, else the sphere.

    (A mesh whose faces do not index its vertices goes to the sphere map, whose checks name the problem.)
    """
    from conformap.mesh.prepare import boundary_loop_count

    if target != "auto":
        return target
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1:] != (3,) or not len(F) or F.dtype.kind not in "iu":
        return "sphere"
    if F.min() < 0 or F.max() >= len(V):
        return "sphere"
    return "disk" if boundary_loop_count(F) == 1 else "sphere"


def sphere_or_disk(job: SurfaceJob, V, F, progress: Progress = None, north_default=None) -> SphereMap | DiskMap:
    """Map a mesh onto the job's target with its options: a SphereMap or a DiskMap."""
    target = resolve_target(job.target, V, F)
    if target == "sphere":
        opts = map_options(job, north_default)
        mapper = SphereMapper(V, F, solver=opts.solver, progress=progress)
        return mapper.map(options=opts, progress=progress)
    from conformap.maps.disk import disk_map

    given = [CLI_FIELDS[n]["flag"] for n in job.options if n not in DISK_FIELDS]
    if given:
        raise OptionError(f"{', '.join(given)} apply to sphere maps only, not to --target {target}")
    kw = {n: job.options[n] for n in DISK_FIELDS if n in job.options}
    return disk_map(V, F, target=target, boundary=job.boundary, progress=progress, **kw)


def map_report(m: SphereMap | DiskMap, notes: list[str] | None = None) -> dict[str, Any]:
    """Everything a map's report holds, as JSON-ready values."""
    d = m.to_dict()
    d["distortion"] = m.distortion()
    d["warnings"] = budget_warnings(m.steps)
    if d["distortion"]["flipped"] and getattr(m, "method", None) == "conformal":
        d["warnings"].insert(0, f"{d['distortion']['flipped']} triangles are still flipped")
    d["notes"] = list(notes or [])
    if isinstance(m, DiskMap):
        return d
    d["target"] = "sphere"
    if d["distortion"]["flipped"]:
        d["notes"].append(
            f"{d['distortion']['flipped']} triangles are flipped or collapsed (their chord triangle does not "
            "turn counter-clockwise about the centre): the paper's method folds triangles where cotangent weights "
            "are negative or protrusions crowd; the default --method conformal repairs them"
        )
    if m.inward:
        d["notes"].append("input faces point inward: each face was reversed for the map; output keeps your faces")
    return d


def budget_warnings(steps) -> list[str]:
    """The warning of a map's steps (:class:`~conformap.Step`): refinements stopped by their budget."""
    out = []
    spent = [st.name for st in steps if st.stopped == "iterations" and st.kept]
    if spent:
        out.append(
            f"{len(spent)} refinement pass{'es' if len(spent) > 1 else ''} ({', '.join(spent)}) stopped at "
            "the step budget, not converged: more steps would lower the angle error further "
            "(--quality best, or --refine-iterations N)"
        )
    return out


def load_scalars(path: str, n: int) -> np.ndarray:
    """Per-vertex values of an overlay file (:func:`conformap.io.neuro.read_overlay`), all finite."""
    from conformap.io.neuro import read_overlay

    values = read_overlay(path, n)
    if not np.all(np.isfinite(values)):
        bad = np.flatnonzero(~np.isfinite(values))
        raise MeshReadError(f"{path}: {bad.size} values are not finite (first at vertex {int(bad[0])})")
    return values


# --- map -----------------------------------------------------------------------------------------


def prepared_pieces(job: MapJob, mf) -> list[Piece]:
    """The pieces to map (:func:`conformap.mesh.prepare.pieces`), from the job's surface options."""
    from conformap.mesh.prepare import pieces

    fill = job.fill_holes is not None
    if fill and job.fill_holes != -1 and job.fill_holes < 3:
        raise OptionError(f"--fill-holes MAX_EDGES must be at least 3, got {job.fill_holes}")
    component = job.component
    if component is not None and component not in ("largest", "all"):
        try:
            component = int(component)
        except ValueError:
            raise OptionError(f"--component must be largest, all or a piece's number, got {component!r}") from None
    V, F, vertex_map, said, changed = mf.V, mf.F, None, [], False
    if job.repair:
        from conformap.mesh.repair import repair_mesh, require_faces

        V, F, vertex_map, rep = repair_mesh(V, F)
        require_faces(F, rep)
        changed = rep.changed
        said = [f"repair: {line}" for line in rep.lines()] or ["repair: nothing to repair"]
    handles = job.remove_handles
    if handles is not None and not 0 < handles < float("inf"):
        raise OptionError(f"--remove-handles SIZE must be a positive number, got {handles!r}")
    parts = pieces(
        V,
        F,
        component=component,
        fill=fill,
        max_hole_edges=None if job.fill_holes in (None, -1) else job.fill_holes,
        keep_loops=1 if job.target in ("disk", "plane") else 0,
        handles=handles,
    )
    if vertex_map is not None:
        for p in parts:
            p.vertices = vertex_map[p.vertices]
            p.faces_changed = p.faces_changed or changed
            p.notes[:0] = said
    return parts


def part_path(output: str | None, piece: Piece, count: int) -> str | None:
    """Where a piece's map goes: the output itself for one piece, ``NAME.partK.EXT`` for each of several."""
    if output is None or count == 1:
        return output
    p = Path(output)
    return str(p.with_suffix("")) + f".part{piece.number}" + p.suffix


#: The overlays ``--write-distortion`` writes, in order: the map's per-vertex distortion
#: (:func:`conformap.mesh.distortion.vertex_distortion`) and the input's mean curvature.
OVERLAYS = ("areal", "angle", "curv")


@dataclass
class _PieceFiles:
    """The files one piece's map is written to (None: not written): planned before it is mapped."""

    mesh: Path | None = None
    vertex_map: Path | None = None
    overlays: dict[str, Path] = field(default_factory=dict)


def _plan_piece(outs: OutputSet, job: MapJob, piece: Piece | None, count: int, whole: bool) -> _PieceFiles:
    """Plan a piece's files in ``outs`` (``piece`` None: the whole input's, for the checks before reading)."""
    from conformap.texture.export import vertex_map_path

    files = _PieceFiles()
    if job.output:
        out = job.output if piece is None else part_path(job.output, piece, count)
        files.mesh = outs.plan(out, "the map")
        if not whole:
            files.vertex_map = outs.plan(vertex_map_path(out), "its index map")
    sphere = piece is None or resolve_target(job.target, piece.V, piece.F) == "sphere"
    if job.write_distortion and sphere:
        prefix = job.write_distortion if count == 1 else f"{job.write_distortion}.part{piece.number}"
        suffix = OVERLAY_SUFFIXES[job.overlay_format]
        files.overlays = {name: outs.plan(f"{prefix}.{name}{suffix}", f"the {name} overlay") for name in OVERLAYS}
    return files


def write_map(outs: OutputSet, files: _PieceFiles, m, mf, piece: Piece, fmt: str | None, job: MapJob) -> dict:
    """Stage a piece's map in the input's vertex order (and its index map when it is not the whole input)."""
    from conformap.texture.export import write_vertex_map

    k = piece.n_input_vertices
    meta = dict(mf.meta, structure=job.structure or mf.meta.get("structure"))
    if isinstance(m, SphereMap):
        radius = job.radius if job.radius is not None else (SPHERE_RADIUS if fmt in NEURO else 1.0)
        P, data = radius * m.S[:k], {"lon": m.lon[:k], "lat": m.lat[:k]}
    else:
        radius = job.radius if job.radius is not None else 1.0
        P, data = radius * m.P[:k], {"u": m.uv[:k, 0], "v": m.uv[:k, 1]}
        meta["geometric_type"] = "Flat"
    F = mf.F if files.vertex_map is None else piece.F_output
    write_mesh(outs.path(files.mesh), P, F, point_data=data, format=fmt, meta=meta)
    written: dict[str, Any] = {"output": str(files.mesh), "output_format": fmt, "radius": radius}
    if files.vertex_map is not None:
        write_vertex_map(outs.path(files.mesh), piece.vertices)
        written["output"] = [str(files.mesh), str(files.vertex_map)]
    return written


def write_distortion(outs: OutputSet, files: _PieceFiles, structure: str | None, m) -> dict:
    """Stage the map's per-vertex distortion and the input's mean curvature as overlays; their paths and means."""
    from conformap.io.neuro import write_overlay
    from conformap.linalg.laplacian import mean_curvature
    from conformap.mesh.distortion import vertex_distortion

    overlays = {**vertex_distortion(m.V, m.S, m.F), "curv": mean_curvature(m.V, m.F)}
    out = {}
    for name, path in files.overlays.items():
        values = overlays[name]
        write_overlay(outs.path(path), values, structure=structure)
        out[name] = {"path": str(path), "mean": float(np.mean(values)), "mean_abs": float(np.mean(np.abs(values)))}
    return out


def _listed(output) -> list:
    return [] if output is None else [output] if isinstance(output, str) else list(output)


def run_map(job: MapJob, progress: Progress = None) -> list[dict[str, Any]]:
    """Run a :class:`MapJob`: one report per piece mapped (one for a whole surface).

    Every output is checked before the mesh is read, and again by its piece's name once the
    pieces are known; all are written together at the end (:class:`conformap.io.outputs.OutputSet`).
    """
    fmt = None if job.output is None else output_format(job.output, job.format)
    _plan_piece(OutputSet([job.input]), job, None, 1, True)  # (the checks, before any work)
    _say(progress, "read")
    mf = read_surface(job)
    parts = prepared_pieces(job, mf)
    reports = []
    with OutputSet([job.input]) as outs:
        plans = [_plan_piece(outs, job, p, len(parts), p.is_whole(len(mf.V))) for p in parts]
        for piece, files in zip(parts, plans, strict=True):
            m = sphere_or_disk(job, piece.V, piece.F, progress)
            _say(progress, "measure distortion")
            rep = map_report(m, [*mf.notes, *piece.notes])
            if piece.label:
                rep["piece"] = piece.to_dict()
            if files.mesh is not None:
                _say(progress, "write")
                rep.update(write_map(outs, files, m, mf, piece, fmt, job))
            if files.overlays and isinstance(m, SphereMap):
                _say(progress, "write distortion")
                structure = job.structure or mf.meta.get("structure")  # the sphere's side, as written
                rep["distortion_overlays"] = write_distortion(outs, files, structure, m)
                paths = [o["path"] for o in rep["distortion_overlays"].values()]
                rep["output"] = [*_listed(rep.get("output")), *paths]
            reports.append(rep)
        outs.commit()
    return reports


# --- texture -------------------------------------------------------------------------------------


def resolved_up(job: TextureJob | FlattenJob, mf) -> tuple[str, str]:
    """The job's up axis for a file read (``auto`` by its format; not given: the job's default) and why."""
    from conformap.render import up_axis

    if job.up is None and job.up_default is not None:
        return job.up_default[0], f"the default: {job.up_default[1]}"
    return up_axis(job.up or "auto", mf.format)


def pole_map(job: SurfaceJob, V, F, progress: Progress = None, up: str = "z") -> SphereMap | DiskMap:
    """The job's map: on the sphere, its north pole at a vertex (default: the highest along ``up``), or
    (its target) the disk or plane."""
    axis = "xyz".index(up)
    return sphere_or_disk(job, V, F, progress, north_default=lambda: int(np.argmax(np.asarray(V)[:, axis])))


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

    A sphere map's are its longitude and latitude (split at the date line and the poles); a disk
    or plane map's come straight from it, no vertex split.
    """
    if isinstance(m, DiskMap):
        t = tx.UVMesh(np.asarray(V, dtype=float), np.asarray(F), m.uv, np.arange(len(V)))
    else:
        t = tx.texture_coordinates(V, F, m.S)
    t.UV = tx.affine_uv(t.UV, scale=job.uv_scale, rotate=job.uv_rotate, shift=tuple(job.uv_shift))
    return t, texture_report(t)


def texture_report(t: tx.UVMesh) -> dict[str, Any]:
    """The seam and pole figures of a textured mesh, for the map report."""
    return {
        "output_vertices": int(len(t.V)),
        "seam_faces": t.seam_faces,
        "pole_faces": t.pole_faces,
        "pole_inside": t.pole_inside,
        "max_u_span": float(t.u_span().max()),
    }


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
    _say(progress, "write")
    keep = [p for p in (job.input, job.image) if p]
    if job.keep_attributes:
        files = uv_into_obj(job.input, job.output, t, img, keep=keep)
    else:
        files = export_textured(job.output, t, img, keep=keep)
    rep = map_report(m, mf.notes)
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
    from conformap.render import flat_figure, up_rotation
    from conformap.texture.export import write_vertex_map
    from conformap.texture.flatten import flat_mesh, pole_rotation

    _say(progress, "read")
    mf = read_surface(job)
    n = len(mf.V)
    if job.pole is not None and not 0 <= job.pole < n:
        raise OptionError(f"--pole {job.pole}: the mesh has vertices 0 to {n - 1}")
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
    S = S if job.pole is None else S @ pole_rotation(S, job.pole).T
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
        pole=job.pole,
        overlay=label,
        overlay_range=[float(finite.min()), float(finite.max())] if finite.size else None,
    )
    return rep
