"""The jobs (plain data) and the steps every job shares: read, check the outputs, map, report."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from conformap._exceptions import MeshReadError, MeshWriteError, OptionError
from conformap._ranges import image_size, in_range
from conformap.io import output_format, read_mesh
from conformap.io.outputs import OutputSet
from conformap.maps.disk import DiskMap
from conformap.maps.options import CLI_FIELDS, MapOptions
from conformap.maps.sphere import SphereMap, SphereMapper
from conformap.refine.tradeoff import checked_density
from conformap.texture import LAYOUTS

#: The map options a disk or plane map takes (the rest place the sphere's puncture, poles and gauge).
DISK_FIELDS = ("quality", "refine_iterations")
#: Formats whose spheres have FreeSurfer's radius by default.
NEURO = ("freesurfer", "gifti")
#: The radii a map may be written at: far from float32's and float64's limits either way.
RADII = (1e-30, 1e30)
#: The largest texture coordinates' scale (either sign).
UV_SCALE = 1e6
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
    boundary : {"conformal", "arclength"}, optional
        Disk maps: the boundary slides along the circle (conformal, the default), or stays where
        arc length puts it; an error for a surface mapped to the sphere.
    density : str, optional
        A per-vertex overlay file: with a balance above 0, the area each part of the surface gets
        is in proportion to it.
    """

    input: str
    options: Mapping[str, Any] = field(default_factory=dict)
    scene_mesh: str | None = None
    target: str = "auto"
    boundary: str | None = None
    density: str | None = None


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
    overlay_format: str | None = None

    def __post_init__(self):
        if self.radius is not None:
            in_range("--radius", self.radius, *RADII)
        if self.overlay_format is not None and self.write_distortion is None:
            raise OptionError("--overlay-format says how --write-distortion writes its overlays: give both, or neither")


@dataclass(frozen=True, kw_only=True)
class TextureJob(SurfaceJob):
    """``conformap texture``: texture coordinates from the map, written as glTF, OBJ + MTL + PNG or PLY.

    The image: ``image`` (a file), ``grid``, ``checker`` or the built-in photograph; ``uv_*``: the
    affine change of the texture coordinates; ``up``: the model's up axis (None or ``auto``: by the
    format or the mesh, :func:`conformap.render.up_axis`), whose highest vertex is the default
    north pole; ``keep_attributes``: write the coordinates into a copy of an OBJ input; ``layout``:
    the sphere's layout on the image (:data:`conformap.texture.LAYOUTS`).
    """

    output: str
    image: str | None = None
    grid: bool = False
    checker: bool = False
    uv_scale: float = 1.0
    uv_rotate: float = 0.0
    uv_shift: tuple[float, float] = (0.0, 0.0)
    up: str | None = None
    keep_attributes: bool = False
    layout: str = "latlong"

    def __post_init__(self):
        if self.layout not in LAYOUTS:
            raise OptionError(f"unknown --layout {self.layout}: choose from {', '.join(LAYOUTS)}")
        if self.layout == "octahedral" and (self.uv_scale != 1 or self.uv_rotate or any(self.uv_shift)):
            raise OptionError(
                "--uv-scale, --uv-rotate and --uv-shift change a latlong texture: not with --layout octahedral"
            )
        in_range("--uv-scale", self.uv_scale, -UV_SCALE, UV_SCALE, nonzero=True)
        in_range("--uv-rotate", self.uv_rotate)
        for shift in self.uv_shift:
            in_range("--uv-shift", shift)


@dataclass(frozen=True, kw_only=True)
class FlattenJob(SurfaceJob):
    """``conformap flatten``: the surface, its sphere and its flat map in one image (and the flat mesh).

    Coloured by ``overlay`` (a per-vertex file) or the input's mean curvature; ``turn_north`` turns a
    vertex to the flat map's north; ``mesh`` also writes the flat map as a mesh with z = 0.
    """

    output: str
    overlay: str | None = None
    name: str | None = None
    units: str | None = None
    projection: str = "latlong"
    turn_north: int | None = None
    mesh: str | None = None
    size: tuple[int, int] = (480, 420)
    up: str | None = None

    def __post_init__(self):
        image_size("--size", self.size)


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
    check_output_path(output, input_path)  # (first: a folder given as the output is said so)
    return None if output is None else output_format(output, forced)


def read_surface(job: SurfaceJob):
    """The job's input mesh (:class:`~conformap.io.MeshFile`)."""
    return read_mesh(job.input, mesh=job.scene_mesh)


def map_options(job: SurfaceJob, pole_default: Callable[[], dict] | None = None) -> MapOptions:
    """The job's :class:`~conformap.MapOptions`; ``pole_default`` gives the poles (``{"north": ...}``,
    with ``"meridian"`` where it has one) where no pole was given."""
    values = dict(job.options)
    if pole_default is not None and not {"north", "north_point", "south", "meridian"} & set(values):
        values.update(pole_default())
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


def load_density(job: SurfaceJob, n: int) -> np.ndarray | None:
    """The job's ``--density`` values for a surface of ``n`` vertices (None without one), checked."""
    if job.density is None:
        return None
    if not job.options.get("balance"):
        raise OptionError("--density shares out the area that a --balance above 0 evens: give --balance too")
    try:
        return checked_density(load_scalars(job.density, n), n)
    except OptionError as exc:
        raise OptionError(f"--density {job.density}: {exc}") from None


def sphere_or_disk(
    job: SurfaceJob, V, F, progress: Progress = None, pole_default=None, density: np.ndarray | None = None
) -> SphereMap | DiskMap:
    """Map a mesh onto the job's target with its options (and ``density``, per vertex of ``V``): a
    SphereMap or a DiskMap."""
    target = resolve_target(job.target, V, F)
    if target == "sphere" and job.boundary is not None:
        raise OptionError(f"--boundary {job.boundary} applies to disk maps; this surface maps to the sphere")
    if target == "sphere":
        opts = map_options(job, pole_default)
        mapper = SphereMapper(V, F, solver=opts.solver, progress=progress)
        return mapper.map(options=opts, progress=progress, density=density)
    if job.density is not None:
        raise OptionError(f"--density applies to sphere maps only, not to --target {target}")
    from conformap.maps.disk import disk_map

    given = [CLI_FIELDS[n]["flag"] for n in job.options if n not in DISK_FIELDS]
    if given:
        verb = "applies" if len(given) == 1 else "apply"
        raise OptionError(f"{', '.join(given)} {verb} to sphere maps only, not to --target {target}")
    kw = {n: job.options[n] for n in DISK_FIELDS if n in job.options}
    return disk_map(V, F, target=target, boundary=job.boundary or "conformal", progress=progress, **kw)


def map_report(m: SphereMap | DiskMap, notes: list[str] | None = None) -> dict[str, Any]:
    """Everything a map's report holds, as JSON-ready values."""
    d = m.to_dict()
    d["distortion"] = m.distortion()
    d["warnings"] = map_warnings(d["distortion"], getattr(m, "method", "conformal"))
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


#: A worst corner needs a look where it is off by more than this many degrees ...
WORST_CORNER_DEG = 60.0
#: ... and this many times the 99th percentile of the corners' errors (the mesh's typical worst).
WORST_OVER_P99 = 3.0


def map_warnings(dist: Mapping[str, float], method: str = "conformal") -> list[str]:
    """What in a map's figures needs a look: triangles still flipped, and a worst corner far above the
    mesh's typical one. (A preset's step budget is its design: a pass stopped by it is no warning.)"""
    out = []
    if dist["flipped"] and method == "conformal":
        out.append(f"{dist['flipped']} triangles are still flipped")
    worst, p99 = dist["angle_max"], dist["angle_p99"]
    if worst > WORST_CORNER_DEG and worst > WORST_OVER_P99 * p99:
        out.append(
            f"the worst corner is {worst:.0f} deg off, {worst / p99:.0f} times the 99th percentile "
            f"({p99:.1f} deg): a sliver of the mesh or a spot the map crowds"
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
