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

from conformap.job.bake import BakeJob, run_bake
from conformap.job.common import (
    DISK_FIELDS,
    NEURO,
    OVERLAY_SUFFIXES,
    PHOTO,
    FlattenJob,
    MapJob,
    SurfaceJob,
    TextureJob,
    check_output_path,
    checked_output,
    load_scalars,
    map_options,
    map_report,
    map_warnings,
    read_surface,
    resolve_target,
    sphere_or_disk,
)
from conformap.job.map import OVERLAYS, part_path, prepared_pieces, run_map
from conformap.job.texture import (
    choose_image,
    pole_map,
    resolved_up,
    run_flatten,
    run_texture,
    texture_report,
    textured,
    upright_poles,
)

__all__ = [
    "SurfaceJob",
    "MapJob",
    "TextureJob",
    "FlattenJob",
    "BakeJob",
    "run_map",
    "run_bake",
    "run_texture",
    "run_flatten",
    "map_report",
    "map_warnings",
    "check_output_path",
    "checked_output",
    "choose_image",
    "load_scalars",
    "map_options",
    "pole_map",
    "read_surface",
    "resolve_target",
    "resolved_up",
    "sphere_or_disk",
    "texture_report",
    "textured",
    "upright_poles",
    "part_path",
    "prepared_pieces",
    "DISK_FIELDS",
    "NEURO",
    "OVERLAYS",
    "OVERLAY_SUFFIXES",
    "PHOTO",
]
