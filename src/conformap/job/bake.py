"""``conformap bake``'s job: a mesh mapped, its layers baked on the texture grid, written as one set.

The textured mesh (glTF, OBJ + MTL + PNG or PLY + PNG) carries the lighting bake as its base
colour (or, without a ``lighting`` layer, the texture); every other layer is an image beside it,
``OUT.LAYER.png``: the object-space normal map as RGB (``(n + 1) / 2``), the tangent-space one
(glTF's material binds it as its normal texture, and the file stores the vertex normals it was
baked with), ambient occlusion as grey (glTF's material also binds it as its occlusion texture), a
scalar layer
colour-mapped for viewing and as ``OUT.LAYER.16.png``, 16-bit grey from its least to its
greatest value on the surface (the report gives both) for analysis.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from conformap._exceptions import OptionError
from conformap._ranges import image_size
from conformap.io.outputs import OutputSet, write_all
from conformap.job.common import Progress, TextureJob, _say, check_output_path, load_scalars, map_report, read_surface
from conformap.job.texture import choose_image, in_layout, pole_map, resolved_up, textured
from conformap.maps.disk import DiskMap

#: The layers of :func:`conformap.texture.bake.bake` a command names, in the order they are written.
LAYERS = ("lighting", "normal", "tangent", "occlusion", "curvature")


@dataclass(frozen=True, kw_only=True)
class BakeJob(TextureJob):
    """``conformap bake``: :class:`TextureJob`'s map and texture coordinates, and layers baked on a
    ``size`` grid (``layers`` of :data:`LAYERS`, and one per ``overlay`` file, named by its stem),
    with a ``margin`` of texels across the seams, ``samples`` rays a texel for occlusion; ``source``: a
    finer mesh of the same shape whose normals, lighting and occlusion are baked (``cage``: how far
    outside a ray towards it starts, a share of the bounding box's diagonal); ``plain``: the
    lighting shades white, not the image."""

    layers: tuple[str, ...] = ("lighting", "normal")
    overlay: tuple[str, ...] = ()
    size: tuple[int, int] = (1024, 1024)
    margin: int = 16
    samples: int = 64
    mask: bool = False
    source: str | None = None
    cage: float = 0.02
    plain: bool = False

    def __post_init__(self):
        super().__post_init__()
        image_size("--size", self.size)
        if not 0 <= self.margin <= 4096:
            raise OptionError(f"--margin must be an integer from 0 to 4096, got {self.margin}")
        unknown = [name for name in self.layers if name not in LAYERS]
        if unknown:
            raise OptionError(f"unknown --layer {', '.join(unknown)}: choose from {', '.join(LAYERS)}")
        if not 0 < self.cage <= 1:
            raise OptionError(f"--cage must be above 0 and at most 1 (a share of the diagonal), got {self.cage}")
        if not 1 <= self.samples <= 4096:
            raise OptionError(f"--samples must be an integer from 1 to 4096, got {self.samples}")
        if not self.layers and not self.overlay:
            raise OptionError("nothing to bake: give a --layer or an --overlay")


def overlay_name(path: str) -> str:
    """The layer name of an overlay file: its name without the suffixes (``lh.sulc`` stays whole)."""
    name = Path(path).name
    for suffix in (".gz", ".npy", ".txt", ".mgh", ".mgz", ".gii", ".shape", ".func"):
        name = name.removesuffix(suffix)
    return name or "overlay"


def layer_paths(output: str, layers: list[str]) -> dict[str, list[Path]]:
    """The images each layer writes beside ``output`` (the base colour's are the textured mesh's)."""
    stem = Path(output).with_suffix("")
    out = {}
    for name in layers:
        if name == "lighting":
            continue
        data = [] if name in ("normal", "tangent", "occlusion", "mask") else [Path(f"{stem}.{name}.16.png")]
        out[name] = [Path(f"{stem}.{name}.png"), *data]
    return out


def run_bake(job: BakeJob, progress: Progress = None) -> dict[str, Any]:
    """Run a :class:`BakeJob`: every file written at once (none if any fails), and the report."""
    from conformap.texture.bake import bake
    from conformap.texture.export import png_bytes, textured_files

    names, extra, keep = _planned(job)
    _say(progress, "read")
    mf = read_surface(job)
    values = {overlay_name(p): load_scalars(p, len(mf.V)) for p in job.overlay}
    source = None if job.source is None else _source(job.source)
    up, up_why = resolved_up(job, mf)
    m = pole_map(job, mf.V, mf.F, progress, up)
    img, texture = choose_image(job, square=isinstance(m, DiskMap))
    t, trep = textured(mf.V, mf.F, m, job)
    img = in_layout(img, t)
    rep = map_report(m, mf.notes)
    t0 = time.perf_counter()
    _say(progress, "rasterise")
    b = bake(
        t.V,
        t.F,
        t.UV,
        job.size,
        layers=names,
        values={name: v[t.vertex_map] for name, v in values.items()},
        image=None if job.plain else img,
        margin=job.margin,
        samples=job.samples,
        source=source,
        cage=job.cage,
        layout=t.layout,
        border=t.border,
        progress=progress,
    )
    seconds = time.perf_counter() - t0
    base = _to_uint8(b.images["lighting"]) if "lighting" in names else img
    files, layers = _layer_files(b, names, extra)
    if job.mask:
        files.append((extra["mask"][0], png_bytes(np.where(b.covered, 255, 0).astype(np.uint8)), "PNG"))
        layers["mask"] = {"file": str(extra["mask"][0]), "as": "the covered texels, white"}
    if "lighting" in names:
        layers = {"lighting": {"file": str(job.output), "as": "base colour"}, **layers}
    _say(progress, "write")
    maps = {"occlusion": _to_uint8(b.images["occlusion"])} if "occlusion" in names else {}
    if "tangent" in names:
        maps.update(normal=_to_uint8(b.images["tangent"]), normals=b.normals)
    written = write_all([*textured_files(job.output, t, base, up, maps), *files], keep=keep)
    bake_report = {"size": list(job.size), "margin": job.margin, "covered": float(b.covered.mean())}
    rep.update(
        texture="white" if job.plain else texture,
        **trep,
        bake={**bake_report, "layers": layers, "seconds": seconds},
        output=[str(f) for f in written],
        up=up,
        up_reason=up_why,
    )
    return rep


def _source(path: str) -> tuple[np.ndarray, np.ndarray]:
    """The finer mesh to bake from, its faces turned outward (the sign of its enclosed volume)."""
    from conformap.io import read_mesh
    from conformap.mesh.geometry import signed_volume

    fine = read_mesh(path)
    F = np.asarray(fine.F)
    return np.asarray(fine.V, dtype=float), (F if signed_volume(fine.V, F) >= 0 else F[:, ::-1])


def _planned(job: BakeJob) -> tuple[list[str], dict[str, list[Path]], tuple[str, ...]]:
    """The layers' names, the images beside the mesh by layer, and the inputs no output may be:
    every file of the set checked before any work (:class:`conformap.io.outputs.OutputSet`)."""
    from conformap.texture.export import TEXTURED_FORMATS, textured_paths

    inputs = tuple(str(p) for p in (job.input, job.image, job.source, *job.overlay) if p)
    check_output_path(job.output, list(inputs), TEXTURED_FORMATS)
    names = [*job.layers, *(overlay_name(p) for p in job.overlay)]
    if len(set(names)) < len(names):
        raise OptionError(f"two layers would have one name: {names}; rename an overlay file")
    extra = layer_paths(job.output, [*names, *(["mask"] if job.mask else [])])
    planned = OutputSet(inputs)
    for path in [*textured_paths(job.output), *(p for ps in extra.values() for p in ps)]:
        planned.plan(path)
    return names, extra, inputs


#: The layers written as images of their own, not colour-mapped data, and what they hold.
RGB_LAYERS = {
    "normal": "object-space normals, (n + 1) / 2",
    "tangent": "tangent-space normals (MikkTSpace frames), (n + 1) / 2, glTF's normal texture",
    "occlusion": "ambient occlusion, 1 open",
}


def _layer_files(b, names: list[str], extra: dict[str, list[Path]]) -> tuple[list, dict[str, dict]]:
    """The images of the layers other than the base colour, as ``(path, bytes, what)``, and their report."""
    from conformap.texture.export import png_bytes

    files, layers = [], {}
    for name in names:
        if name == "lighting":
            continue
        data, paths = b.images[name], extra[name]
        if name in RGB_LAYERS:
            files.append((paths[0], png_bytes(_to_uint8(data)), "PNG"))
            layers[name] = {"file": str(paths[0]), "as": RGB_LAYERS[name]}
            continue
        lo, hi = _range(data, b.covered)
        files.append((paths[0], png_bytes(_colour_mapped(data, lo, hi)), "PNG"))
        files.append((paths[1], png_bytes(_sixteen_bit(data, lo, hi)), "PNG"))
        layers[name] = {"file": str(paths[0]), "data": str(paths[1]), "min": lo, "max": hi}
    return files, layers


def _to_uint8(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(x, 0.0, 1.0) * 255.0).astype(np.uint8)


def _range(data: np.ndarray, covered: np.ndarray) -> tuple[float, float]:
    vals = data[covered] if covered.any() else data.ravel()
    return float(vals.min()), float(vals.max())


def _unit(data: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.clip((data - lo) / (hi - lo), 0.0, 1.0) if hi > lo else np.zeros_like(data)


def _sixteen_bit(data: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``data`` as 16-bit grey: 0 at ``lo``, 65535 at ``hi``."""
    return np.round(_unit(data, lo, hi) * 65535.0).astype(np.uint16)


def _colour_mapped(data: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``data`` through a blue-white-red ramp from ``lo`` to ``hi`` (symmetric about 0 where it spans it)."""
    if lo < 0 < hi:
        lo, hi = -max(-lo, hi), max(-lo, hi)
    u = _unit(data, lo, hi)[..., None]
    blue, white, red = np.array([0.23, 0.30, 0.75]), np.array([0.87, 0.87, 0.87]), np.array([0.71, 0.02, 0.15])
    rgb = np.where(u < 0.5, blue + (white - blue) * (2 * u), white + (red - white) * (2 * u - 1))
    return _to_uint8(rgb)
