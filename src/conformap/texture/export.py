"""Write textured meshes that 3D tools open: binary glTF, OBJ + MTL + PNG, PLY with uv.

Needs the ``texture`` extra (trimesh for glTF, Pillow for the images; OBJ and its MTL are
conformap's own, PLY meshio's). Every file is written atomically; each export also writes ``<name>.vertex_map.txt``,
the input vertex of every output vertex (seam copies make the two differ), so
per-vertex data of the input line up with ``data[vertex_map]``.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from conformap._exceptions import MeshWriteError, OptionError
from conformap._optional import require
from conformap.io import mesh_suffix
from conformap.io.files import write_bytes
from conformap.io.outputs import write_all
from conformap.mesh.projection import gltf_rotation
from conformap.texture import UVMesh

__all__ = ["write_vertex_map", "TEXTURED_FORMATS", "export_textured", "textured_files", "write_png", "uv_into_obj"]

TEXTURED_FORMATS = (".glb", ".gltf", ".obj", ".ply")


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
    return write_bytes(path, png_bytes(img), what="PNG")


def png_bytes(img: np.ndarray) -> bytes:
    """An RGB(A) uint8 image, or a (h, w) uint16 one (16-bit grey, for data), encoded as PNG."""
    image = require("PIL.Image", extra="texture", package="pillow", feature="writing PNG images")
    buf = io.BytesIO()
    image.fromarray(np.ascontiguousarray(img)).save(buf, format="PNG")  # (uint16: mode I;16)
    return buf.getvalue()


def _trimesh(t: UVMesh, img: np.ndarray, name: str, up: str, extra: Mapping[str, np.ndarray] | None = None):
    """The textured mesh as trimesh's, turned to glTF's frame (:func:`conformap.mesh.projection.gltf_rotation`);
    with ``extra`` maps (``"occlusion"`` (h, w) uint8, the R channel of ``occlusionTexture``;
    ``"normal"`` (h, w, 3) uint8, ``normalTexture`` in tangent space, with ``"normals"`` (k, 3), the
    vertex normals it was baked with), a PBR material binding them."""
    trimesh = require("trimesh", extra="texture", feature="textured export")
    image = require("PIL.Image", extra="texture", package="pillow", feature="textured export")
    base = image.fromarray(np.ascontiguousarray(img[..., :3]))
    extra = dict(extra or {})
    R = gltf_rotation(up)
    if "occlusion" not in extra and "normal" not in extra:
        material = trimesh.visual.material.SimpleMaterial(image=base, diffuse=(255, 255, 255, 255), name=name)
    else:
        bound = {}
        if "occlusion" in extra:
            occlusion = np.repeat(extra["occlusion"][..., None], 3, axis=2)
            bound["occlusionTexture"] = image.fromarray(np.ascontiguousarray(occlusion))
        if "normal" in extra:
            bound["normalTexture"] = image.fromarray(np.ascontiguousarray(extra["normal"]))
        material = trimesh.visual.material.PBRMaterial(
            name=name, baseColorTexture=base, metallicFactor=0.0, roughnessFactor=1.0, **bound
        )
    visual = trimesh.visual.TextureVisuals(uv=t.UV, material=material)
    V = np.asarray(t.V, dtype=float) @ R.T
    normals = extra.get("normals")
    normals = None if normals is None else np.asarray(normals, dtype=float) @ R.T
    return trimesh.Trimesh(V, t.F, visual=visual, vertex_normals=normals, process=False)


def textured_paths(path: str | os.PathLike, copy: bool = False) -> list[Path]:
    """Every file :func:`export_textured` writes for ``path`` (``copy``: :func:`uv_into_obj`'s), in its order.

    Examples
    --------
    >>> [p.name for p in textured_paths("out/ball.obj")]
    ['ball.png', 'ball.mtl', 'ball.obj', 'ball.vertex_map.txt']
    """
    p = Path(path)
    suffix, stem = p.suffix.lower(), p.with_suffix("")
    if copy or suffix == ".obj":
        files = [stem.with_suffix(".png"), stem.with_suffix(".mtl"), p]
    elif suffix == ".ply":
        files = [stem.with_suffix(".png"), p]
    else:
        files = [p]
    return files if copy else [*files, vertex_map_path(p)]


def export_textured(
    path: str | os.PathLike, t: UVMesh, img: np.ndarray | None = None, *, keep=(), up: str = "z"
) -> list[Path]:
    """Write a textured mesh; the suffix picks the format.

    ``.glb``: one binary glTF file with the image embedded; ``.gltf``: glTF's JSON form, its
    buffers and the image embedded as data URIs (one file, nothing beside it to lose); both in
    glTF's frame, +Y up and the front towards +Z (the surface's ``up`` axis turned to +Y). ``.obj``: the OBJ with
    ``vt`` coordinates, ``<name>.mtl`` and ``<name>.png`` beside it. ``.ply``: the
    mesh with per-vertex ``texture_u``/``texture_v`` (and ``input_index``), plus
    ``<name>.png``. All formats also get ``<name>.vertex_map.txt``.

    Parameters
    ----------
    path : str or path-like
    t : UVMesh, from :func:`conformap.texture_mesh` or :func:`conformap.texture.texture_coordinates`
    img : (h, w, 3) uint8 array, optional
        The texture (default: the built-in photograph, :func:`conformap.texture.photo_texture`).
    keep : sequence of paths
        Files the set must not overwrite (``conformap texture`` passes its input mesh and image).
    up : {"z", "y", "x"}
        The surface's up axis (glTF's files turn it to +Y; the other formats keep the coordinates).

    Returns
    -------
    list of pathlib.Path, every file written

    Raises
    ------
    MeshWriteError
        Unknown suffix, missing folder, an output that is one of ``keep``, or a failed write:
        then no file of the set is new and none is replaced.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import conformap
    >>> t = conformap.texture_mesh(*conformap.gallery.icosphere(2), quality="fast")
    >>> with tempfile.TemporaryDirectory() as d:
    ...     files = conformap.export_textured(pathlib.Path(d) / "ball.glb", t)
    ...     [f.name for f in files]
    ['ball.glb', 'ball.vertex_map.txt']
    """
    # One set: nothing is replaced unless every file was written, and never the user's inputs.
    return write_all(textured_files(path, t, img, up), keep=tuple(keep))


def textured_files(
    path: str | os.PathLike,
    t: UVMesh,
    img: np.ndarray | None = None,
    up: str = "z",
    extra: Mapping[str, np.ndarray] | None = None,
) -> list:
    """The files :func:`export_textured` writes, as ``(path, bytes, what)`` for
    :func:`conformap.io.outputs.write_all` (a command writing more files adds them to one set);
    glTF's material also binds the ``extra`` maps (:func:`_trimesh`: occlusion, a tangent-space
    normal map and the vertex normals it needs), where given."""
    if not isinstance(t, UVMesh):
        raise OptionError(f"export_textured needs a UVMesh (from conformap.texture_mesh), got {type(t).__name__}")
    p = Path(path)
    if img is None:
        from conformap.texture import photo_texture

        img = photo_texture()
    suffix = p.suffix.lower()
    if suffix not in TEXTURED_FORMATS:
        raise MeshWriteError(
            f"{p}: unknown textured format {suffix or '(none)'}; use one of {', '.join(TEXTURED_FORMATS)}"
        )
    stem = p.with_suffix("")
    files: list[tuple[Path, bytes, str]] = []
    normals = extra is not None and "normals" in extra  # (glTF stores them where a normal map needs them)
    if suffix == ".glb":
        trimesh = require("trimesh", extra="texture", feature="textured export")
        scene = trimesh.Scene(_trimesh(t, img, p.stem, up, extra))
        files.append((p, trimesh.exchange.gltf.export_glb(scene, include_normals=normals), "GLB"))
    elif suffix == ".gltf":
        trimesh = require("trimesh", extra="texture", feature="textured export")
        parts = trimesh.exchange.gltf.export_gltf(
            trimesh.Scene(_trimesh(t, img, p.stem, up, extra)), embed_buffers=True, include_normals=normals
        )
        (data,) = (v for k, v in parts.items() if k.endswith(".gltf"))  # (embedded: the JSON is all)
        files.append((p, data, "glTF"))
    elif suffix == ".obj":
        # (written here, not by trimesh: its writer and its import took 1.0 and 0.5 s of the brain's
        # 8 s texture command, and spelled the numbers to 8 decimals)
        from conformap.io.obj import textured_obj_bytes

        files += [
            (stem.with_suffix(".png"), png_bytes(img[..., :3]), "PNG"),
            (stem.with_suffix(".mtl"), _mtl_bytes(f"{p.stem}.png"), "MTL"),
            (p, textured_obj_bytes(t.V, t.UV, t.F, f"{p.stem}.mtl", MATERIAL), "OBJ"),
        ]
    else:
        meshio = require("meshio", extra="io", feature="writing PLY files")
        point_data = {"texture_u": t.UV[:, 0], "texture_v": t.UV[:, 1], "input_index": t.vertex_map.astype(float)}
        mesh = meshio.Mesh(np.asarray(t.V, float), [("triangle", np.asarray(t.F, np.int32))], point_data=point_data)
        buf = io.BytesIO()
        meshio.ply.write(buf, mesh, binary=True)
        files += [(stem.with_suffix(".png"), png_bytes(img), "PNG"), (p, buf.getvalue(), "PLY")]
    files.append((vertex_map_path(p), _vertex_map_text(t.vertex_map), "index map"))
    return files


#: The material the textured OBJ files name (their MTL's one, the PNG beside them its diffuse map).
MATERIAL = "conformap_texture"


def _mtl_bytes(png: str) -> bytes:
    return f"newmtl {MATERIAL}\nKa 1 1 1\nKd 1 1 1\nmap_Kd {png}\n".encode()


def vertex_map_path(path: str | os.PathLike) -> Path:
    """``NAME.vertex_map.txt`` for ``NAME.EXT``; a name without a mesh suffix (FreeSurfer's ``lh.sphere``)
    keeps its whole name: ``lh.sphere.vertex_map.txt``, not ``lh.vertex_map.txt``."""
    p = Path(path)
    return p.with_name(p.name[: len(p.name) - len(mesh_suffix(p.name))] + ".vertex_map.txt")


def _vertex_map_text(vertex_map: np.ndarray) -> bytes:
    return ("\n".join(map(str, np.asarray(vertex_map).tolist())) + "\n").encode()


def write_vertex_map(path: str | os.PathLike, vertex_map: np.ndarray) -> Path:
    """Write ``<path without suffix>.vertex_map.txt``: the input vertex of each output vertex, one per line.

    Returns
    -------
    pathlib.Path
        The index map's path.
    """
    return write_bytes(vertex_map_path(Path(path)), _vertex_map_text(vertex_map), what="index map")


def uv_into_obj(
    source: str | os.PathLike, path: str | os.PathLike, t: UVMesh, img: np.ndarray | None = None, *, keep=()
) -> list[Path]:
    """Write a copy of the user's own OBJ file with the texture coordinates in it, everything else kept.

    The copy has the source's lines in order (vertices, normals, groups, smoothing, comments), its
    own ``vt`` lines replaced by the map's (one per :class:`~conformap.texture.UVMesh` vertex, at the
    top), each face corner's texture index pointing at them (OBJ gives every corner its own: no
    vertex is split) with its vertex and normal indices as they were, and ``mtllib``/``usemtl``
    naming ``<name>.mtl`` and ``<name>.png`` written beside it (the source's material lines are
    kept as comments). Its vertex order is the source's, so no index map is needed.

    Parameters
    ----------
    source : path, the OBJ ``t`` was made from (its faces in file order are ``t.F``'s rows)
    path : path, the copy
    t : UVMesh
    img : (h, w, 3) uint8 array, optional (default: the built-in photograph)
    keep : paths the set must not overwrite

    Returns
    -------
    list of pathlib.Path
    """
    from conformap.io.obj import BOM

    src, p = Path(source), Path(path)
    if p.suffix.lower() != ".obj" or src.suffix.lower() != ".obj":
        raise MeshWriteError(f"{p}: texture coordinates go into a copy of an OBJ input as OBJ (got {src.name})")
    if img is None:
        from conformap.texture import photo_texture

        img = photo_texture()
    text = src.read_bytes().removeprefix(BOM).decode("utf-8", errors="replace").splitlines()
    out = [
        f"# {src.name} with texture coordinates from its conformal map (conformap); every other line kept",
        f"mtllib {p.stem}.mtl",
    ]
    out += [f"vt {u:.9g} {v:.9g}" for u, v in t.UV]
    face = 0
    for line in text:
        head = line[:2]
        if head in ("vt", "vt\t") and line[:3].rstrip() == "vt":
            continue  # (the map's replace the source's)
        if line.startswith(("mtllib", "usemtl")):
            out.append(f"# {line}")
            continue
        if head in ("f ", "f\t"):
            if face == 0:
                out.append(f"usemtl {MATERIAL}")
            corners = line.split()[1:]
            new = []
            for k, corner in enumerate(corners):
                parts = corner.split("/")
                vn = parts[2] if len(parts) > 2 else ""
                new.append(f"{parts[0]}/{t.F[face, k] + 1}" + (f"/{vn}" if vn else ""))
            out.append("f " + " ".join(new))
            face += 1
            continue
        out.append(line)
    if face != len(t.F):
        raise MeshWriteError(f"{src}: holds {face} faces, the textured mesh {len(t.F)}: not the file it was made from")
    files = [
        (p.with_suffix(".png"), png_bytes(img), "PNG"),
        (p.with_suffix(".mtl"), _mtl_bytes(f"{p.stem}.png"), "MTL"),
        (p, ("\n".join(out) + "\n").encode(), "OBJ"),
    ]
    return write_all(files, keep=tuple(keep))
