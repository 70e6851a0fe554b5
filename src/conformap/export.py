"""Write textured meshes that 3D tools open: binary glTF, OBJ + MTL + PNG, PLY with uv.

Needs the ``texture`` extra (trimesh and Pillow, the field's exporters). Every
file is written atomically; each export also writes ``<name>.vertex_map.txt``,
the input vertex of every output vertex (seam copies make the two differ), so
per-vertex data of the input line up with ``data[vertex_map]``.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ._exceptions import MeshWriteError
from ._optional import require
from .io import check_writable, write_bytes, write_mesh
from .texture import UVMesh

__all__ = ["write_vertex_map", "TEXTURED_FORMATS", "export_textured", "write_png"]

TEXTURED_FORMATS = (".glb", ".obj", ".ply")


def write_png(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Write an RGB(A) uint8 image as PNG, atomically.

    Parameters
    ----------
    path : str or path-like
    img : (h, w, 3) or (h, w, 4) uint8 array

    Returns
    -------
    pathlib.Path
    """
    image = require("PIL.Image", extra="texture", package="pillow", feature="writing PNG images")
    buf = io.BytesIO()
    image.fromarray(np.ascontiguousarray(img)).save(buf, format="PNG")
    return write_bytes(path, buf.getvalue(), what="PNG")


def _trimesh(t: UVMesh, img: np.ndarray, name: str):
    trimesh = require("trimesh", extra="texture", feature="textured export")
    image = require("PIL.Image", extra="texture", package="pillow", feature="textured export")
    material = trimesh.visual.material.SimpleMaterial(
        image=image.fromarray(np.ascontiguousarray(img[..., :3])), diffuse=(255, 255, 255, 255), name=name
    )
    visual = trimesh.visual.TextureVisuals(uv=t.UV, material=material)
    return trimesh.Trimesh(t.V, t.F, visual=visual, process=False)


def export_textured(path: str | os.PathLike, t: UVMesh, img: np.ndarray) -> list[Path]:
    """Write a textured mesh; the suffix picks the format.

    ``.glb``: one binary glTF file with the image embedded. ``.obj``: the OBJ with
    ``vt`` coordinates, ``<name>.mtl`` and ``<name>.png`` beside it. ``.ply``: the
    mesh with per-vertex ``texture_u``/``texture_v`` (and ``input_index``), plus
    ``<name>.png``. All formats also get ``<name>.vertex_map.txt``.

    Parameters
    ----------
    path : str or path-like
    t : UVMesh, from :func:`conformap.texture.texture_coordinates`
    img : (h, w, 3) uint8 array

    Returns
    -------
    list of pathlib.Path, every file written

    Raises
    ------
    MeshWriteError
        Unknown suffix, missing folder, or a failed write (no half-written file remains).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in TEXTURED_FORMATS:
        raise MeshWriteError(
            f"{p}: unknown textured format {suffix or '(none)'}; use one of {', '.join(TEXTURED_FORMATS)}"
        )
    check_writable(p)
    stem = p.with_suffix("")
    written: list[Path] = []
    if suffix == ".glb":
        trimesh = require("trimesh", extra="texture", feature="textured export")
        data = trimesh.exchange.gltf.export_glb(trimesh.Scene(_trimesh(t, img, p.stem)))
        written.append(write_bytes(p, data, what="GLB"))
    elif suffix == ".obj":
        trimesh = require("trimesh", extra="texture", feature="textured export")
        text, files = trimesh.exchange.obj.export_obj(
            _trimesh(t, img, p.stem), include_texture=True, return_texture=True, mtl_name=f"{p.stem}.mtl"
        )
        for name, data in files.items():  # the material and the image first, then the OBJ naming them
            written.append(write_bytes(p.parent / name, data, what=Path(name).suffix[1:].upper()))
        written.append(write_bytes(p, text.encode(), what="OBJ"))
    else:
        written.append(write_png(stem.with_suffix(".png"), img))
        point_data = {"texture_u": t.UV[:, 0], "texture_v": t.UV[:, 1], "input_index": t.vertex_map.astype(float)}
        written.append(write_mesh(p, t.V, t.F, point_data=point_data))
    written.append(write_vertex_map(p, t.vertex_map))
    return written


def write_vertex_map(path: str | os.PathLike, vertex_map: np.ndarray) -> Path:
    """Write ``<path without suffix>.vertex_map.txt``: the input vertex of each output vertex, one per line.

    Returns
    -------
    pathlib.Path
        The index map's path.
    """
    p = Path(path)
    text = "\n".join(map(str, np.asarray(vertex_map).tolist())) + "\n"
    return write_bytes(Path(f"{p.with_suffix('')}.vertex_map.txt"), text.encode(), what="index map")
