"""``conformap view``'s job: a mesh mapped (or its sphere read), written as one HTML viewer."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from conformap import texture as tx
from conformap._exceptions import MeshReadError, OptionError
from conformap._optional import installed
from conformap.io import read_mesh
from conformap.io.outputs import write_all
from conformap.job.common import Progress, TextureJob, _say, check_output_path, load_scalars, map_report, read_surface
from conformap.job.texture import choose_image, pole_map, resolved_up, textured
from conformap.maps.disk import DiskMap
from conformap.view import report_lines, viewer_page

#: What the viewer writes.
VIEW_SUFFIXES = (".html", ".htm")


@dataclass(frozen=True, kw_only=True)
class ViewJob(TextureJob):
    """``conformap view``: the surface, its sphere map (``sphere``: read from a file of the same
    faces instead, e.g. FreeSurfer's ``lh.sphere``) and, with ``flat``, its flat latitude/longitude
    map, in one HTML page; coloured by the texture (the grid unless an image is given; shown first
    where asked for), the mean curvature (else first), the map's angle and areal distortion and
    each ``overlay`` file; ``title`` (default: the input's name)."""

    sphere: str | None = None
    flat: bool = False
    overlay: tuple[str, ...] = ()
    title: str | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.layout != "latlong":
            raise OptionError("the viewer shows the latlong layout: --layout is not an option of view")


def _read_sphere(path: str, F: np.ndarray, n: int) -> np.ndarray:
    """A sphere map read from a file: the same faces as the surface, its points made unit."""
    sf = read_mesh(path)
    if len(sf.V) != n or not np.array_equal(np.asarray(sf.F), np.asarray(F)):
        raise MeshReadError(
            f"{path}: {len(sf.V)} vertices and {len(sf.F)} faces, not the surface's {n} and {len(F)} faces "
            "in the same order: not its sphere"
        )
    S = np.asarray(sf.V, dtype=float)
    S = S - S.mean(axis=0)
    r = np.linalg.norm(S, axis=1)
    if not np.all(r > 0):
        bad = np.flatnonzero(r == 0)
        raise MeshReadError(f"{path}: {bad.size} points at the centre (first vertex {int(bad[0])}): not a sphere")
    return S / r[:, None]


def run_view(job: ViewJob, progress: Progress = None) -> dict[str, Any]:
    """Run a :class:`ViewJob`: the page written (nothing on any failure), and the report."""
    from conformap.mesh.distortion import distortion_summary

    inputs = [p for p in (job.input, job.image, job.sphere, *job.overlay) if p]
    check_output_path(job.output, inputs, VIEW_SUFFIXES)
    _say(progress, "read")
    mf = read_surface(job)
    V, F = np.asarray(mf.V, dtype=float), np.asarray(mf.F)
    loaded = {Path(p).name: load_scalars(p, len(V)) for p in job.overlay}
    if len(loaded) < len(job.overlay):
        raise OptionError(f"two overlays have one file name: {', '.join(job.overlay)}; rename one")
    up, _ = resolved_up(job, mf)
    disk = False
    if job.sphere is not None:
        S = _read_sphere(job.sphere, F, len(V))
        rep = {"method": f"read ({job.sphere})", "distortion": distortion_summary(V, S, F), "notes": []}
        t = tx.texture_coordinates(V, F, S)
    else:
        m = pole_map(job, V, F, progress, up)
        rep = map_report(m, mf.notes)
        t, _ = textured(V, F, m, job)
        disk = isinstance(m, DiskMap)
        S = np.asarray(m.P, dtype=float) if disk else m.S
    _say(progress, "viewer")
    summary = report_lines(rep)
    own = _own_texture(job, V)
    if own is not None:  # (a textured glTF shows its own texture on its own split vertices)
        t, image_png, name = own[0], own[1], "the file's own texture"
    else:
        image_png, name = _texture_png(job, disk, rep)
    page = viewer_page(
        V,
        F,
        S,
        uv=t,
        image_png=image_png or b"",
        texture_name=name,
        overlays=loaded,
        shown=None if job.image or job.grid or job.checker or own else "mean curvature",
        flat=job.flat,
        title=job.title or mf.path.name,
        summary=summary,
        up=up,
        target=m.target if disk else None,
    ).encode("utf-8")
    written = write_all([(job.output, page, "HTML")], keep=tuple(inputs))
    rep.update(output=[str(p) for p in written], up=up, summary=summary, viewer_bytes=len(page))
    return rep


def _own_texture(job: ViewJob, V: np.ndarray) -> tuple[tx.UVMesh, bytes] | None:
    """A textured glTF's own texture (where no texture option is given): its split vertices as a
    UVMesh onto ``V`` (the reader merged them by exact position) and its image as PNG; else None."""
    from conformap.io import gltf_texture

    own = None if job.image or job.grid or job.checker else gltf_texture(job.input, job.scene_mesh)
    if own is None:
        return None
    Vs, Fs, UV, img = own
    index = {row.tobytes(): i for i, row in enumerate(np.ascontiguousarray(V, dtype=float))}
    vertex_map = np.array([index.get(row.tobytes(), -1) for row in np.ascontiguousarray(Vs, dtype=float)])
    if (vertex_map < 0).any():
        return None
    from conformap.texture.export import png_bytes

    return tx.UVMesh(np.asarray(Vs, dtype=float), Fs, UV, vertex_map), png_bytes(img)


def _texture_png(job: ViewJob, square: bool, rep: dict) -> tuple[bytes | None, str]:
    """The job's image as PNG (the grid unless an image or the checkerboard is asked for) and its
    name; no image (with a note) where Pillow is missing."""
    if installed("PIL.Image") is None:
        rep["notes"].append("no texture in the viewer: Pillow is missing (pip install 'conformap[texture]')")
        return None, "no texture"
    from conformap.texture.export import png_bytes

    img, name = choose_image(job, square=square) if job.image or job.checker else (tx.grid_texture(), "grid")
    return png_bytes(img), name
