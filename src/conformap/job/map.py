"""``conformap map``'s job: the pieces of a surface mapped, each written with its index map and overlays."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from conformap._exceptions import GenusError, NotClosedError, OptionError
from conformap.io import output_format, write_mesh
from conformap.io.neuro import SPHERE_RADIUS
from conformap.io.outputs import OutputSet
from conformap.job.common import (
    NEURO,
    OVERLAY_SUFFIXES,
    MapJob,
    Progress,
    _say,
    load_density,
    map_report,
    read_surface,
    resolve_target,
    sphere_or_disk,
)
from conformap.maps.sphere import SphereMap
from conformap.mesh.geometry import planar_orientation
from conformap.mesh.prepare import Piece
from conformap.mesh.stored import SINGLE_PRECISION, stored_sphere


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
        if rep.opened_edges and not fill and job.target != "disk":
            raise NotClosedError(
                f"the repair {'; '.join(rep.dropped_faces())}, which opened {rep.opened_edges} boundary edges: add "
                "--fill-holes to close them"
            )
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
    for p in parts:
        if p.handles_left:
            subject = p.label or "the surface"
            raise GenusError(f"{subject}: --remove-handles {handles:g} cut {len(p.handles)} handles; {p.handles_left}")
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
        suffix = OVERLAY_SUFFIXES[job.overlay_format or "freesurfer"]
        files.overlays = {name: outs.plan(f"{prefix}.{name}{suffix}", f"the {name} overlay") for name in OVERLAYS}
    return files


def write_map(outs: OutputSet, files: _PieceFiles, m, mf, piece: Piece, fmt: str | None, job: MapJob) -> dict:
    """Stage a piece's map in the input's vertex order (and its index map when it is not the whole input)."""
    from conformap.texture.export import write_vertex_map

    k = piece.n_input_vertices
    meta = dict(mf.meta, structure=job.structure or mf.meta.get("structure"))
    F = mf.F if files.vertex_map is None else piece.F_output
    single = output_format(files.mesh, fmt) in SINGLE_PRECISION
    written: dict[str, Any] = {"output": str(files.mesh), "output_format": fmt}
    if isinstance(m, SphereMap):
        radius = job.radius if job.radius is not None else (SPHERE_RADIUS if fmt in NEURO else 1.0)
        P, data, stored = _stored_sphere(m, k, F, radius, single)
        written.update(stored)
    else:
        radius = job.radius if job.radius is not None else 1.0
        P, data = radius * m.P[:k], {"u": m.uv[:k, 0], "v": m.uv[:k, 1]}
        meta["geometric_type"] = "Flat"
        if single:  # (a planar map's file: its flips counted on the numbers it holds)
            w = P.astype(np.float32).astype(float)
            flipped = int(np.count_nonzero(planar_orientation(w[:, 0] + 1j * w[:, 1], F) <= 0))
            written["distortion"] = dict(m.distortion(), flipped=flipped)
    write_mesh(outs.path(files.mesh), P, F, point_data=data, format=fmt, meta=meta)
    written["radius"] = radius
    if files.vertex_map is not None:
        write_vertex_map(outs.path(files.mesh), piece.vertices)
        written["output"] = [str(files.mesh), str(files.vertex_map)]
    return written


def _stored_sphere(m: SphereMap, k: int, F: np.ndarray, radius: float, single: bool):
    """What a file stores of a sphere map's first ``k`` vertices: the points, their longitude and
    latitude, and the report's changes (the file's own figures where it holds float32, turned by
    :func:`conformap.mesh.stored.stored_sphere` where rounding would fold triangles)."""
    from conformap.mesh.distortion import distortion_summary
    from conformap.mesh.projection import spherical_coordinates

    S = m.S[:k]
    if not single:
        return radius * S, {"lon": m.lon[:k], "lat": m.lat[:k]}, {}
    stored = stored_sphere(S, F, radius, np.float32, turn=m.poles is None)
    if stored.rotation is not None:
        S = S @ stored.rotation.T
    lon, lat = spherical_coordinates(S)
    unit = stored.P / np.linalg.norm(stored.P, axis=1, keepdims=True)
    report: dict[str, Any] = {
        "distortion": dict(distortion_summary(m.V[:k], unit, F), flipped=stored.flipped),
        "stored": {
            "dtype": "float32",
            "folded_by_rounding": stored.folded_by_rounding,
            "turned_deg": stored.turned_degrees,
        },
    }
    if stored.folded_by_rounding:
        turned = (
            f"turned {stored.turned_degrees:.3g} deg to put them at a pole, " if stored.rotation is not None else ""
        )
        report["stored_note"] = (
            f"float32 rounding folds {stored.folded_by_rounding} of the map's most crowded triangles; the map "
            f"written is {turned}{stored.flipped} flipped in the file (OBJ, PLY and OFF store doubles)"
        )
    return stored.P, {"lon": lon, "lat": lat}, report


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
    _plan_piece(OutputSet([job.input]), job, None, 1, True)  # (the checks, before any work)
    fmt = None if job.output is None else output_format(job.output, job.format)
    _say(progress, "read")
    mf = read_surface(job)
    density = load_density(job, len(mf.V))
    parts = prepared_pieces(job, mf)
    reports = []
    with OutputSet([job.input]) as outs:
        plans = [_plan_piece(outs, job, p, len(parts), p.is_whole(len(mf.V))) for p in parts]
        for piece, files in zip(parts, plans, strict=True):
            m = sphere_or_disk(job, piece.V, piece.F, progress, density=piece.per_vertex(density))
            _say(progress, "measure distortion")
            rep = map_report(m, [*mf.notes, *piece.notes])
            if piece.faces_changed or piece.holes or piece.handles:
                rep["warnings"].append(
                    "the input was changed before its map (see the notes): the map is the changed surface's"
                )
            if piece.label:
                rep["piece"] = piece.to_dict()
            if files.mesh is not None:
                _say(progress, "write")
                rep.update(write_map(outs, files, m, mf, piece, fmt, job))
                if "stored_note" in rep:
                    rep["notes"].append(rep.pop("stored_note"))
            if files.overlays and isinstance(m, SphereMap):
                _say(progress, "write distortion")
                structure = job.structure or mf.meta.get("structure")  # the sphere's side, as written
                rep["distortion_overlays"] = write_distortion(outs, files, structure, m)
                paths = [o["path"] for o in rep["distortion_overlays"].values()]
                rep["output"] = [*_listed(rep.get("output")), *paths]
            reports.append(rep)
        outs.commit()
    return reports
