"""Baking's cost on the texture grid: each stage's seconds, per mesh and size.

Run: python benchmarks/bake.py [MESH ...] [--size 2048] [--occlusion-size 1024] [--samples 64]
[--layout latlong|octahedral]

MESH is a name in ../shared/meshes or ``icosphere:K`` (``speed.load``; default the 151k-vertex
brain). Per mesh: the map (balanced) and its texture coordinates, then, timed apart, the
rasterisation, a lighting + normal bake at ``--size``, and an occlusion bake at
``--occlusion-size`` with ``--samples`` rays a texel (skipped without embreex). Open3D's
``bake_vertex_attr_textures`` of the normals on the same mesh, coordinates and size is timed
beside it where Open3D installs. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from conformap import sphere_map
from conformap.mesh.geometry import vertex_normals
from conformap.texture import texture_coordinates
from conformap.texture.bake import bake
from conformap.texture.raster import rasterise
from speed import load  # (this folder is on sys.path when run as a script)


def _timed(f, *a, **k):
    t0 = time.perf_counter()
    out = f(*a, **k)
    return out, time.perf_counter() - t0


def _open3d(t, size: int) -> float | None:
    try:
        import open3d as o3d
    except ImportError:
        return None
    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor(t.V.astype(np.float32))
    mesh.triangle.indices = o3d.core.Tensor(t.F.astype(np.int32))
    mesh.vertex.normals = o3d.core.Tensor(vertex_normals(t.V, t.F).astype(np.float32))
    mesh.triangle.texture_uvs = o3d.core.Tensor(t.UV[t.F].astype(np.float32))
    _, s = _timed(mesh.bake_vertex_attr_textures, size, {"normals"}, margin=16)
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("meshes", nargs="*", default=["brain_rh_white_pycortex_S1"])
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--occlusion-size", type=int, default=1024)
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--layout", choices=("latlong", "octahedral"), default="latlong")
    args = ap.parse_args()
    for name in args.meshes:
        V, F = load(name)
        m, s_map = _timed(sphere_map, V, F)
        t, s_uv = _timed(texture_coordinates, V, F, m.S, layout=args.layout)
        lay = {"layout": args.layout, "border": t.border}
        N = vertex_normals(V, F)[t.vertex_map]
        _, s_raster = _timed(rasterise, t.UV, t.F, (args.size, args.size))
        _, s_light = _timed(bake, t.V, t.F, t.UV, args.size, layers=["lighting", "normal"], normals=N, **lay)
        print(f"{name}: {len(V)} vertices; map {s_map:.2f} s, {args.layout} texture coordinates {s_uv:.2f} s")
        print(f"  {args.size}^2: rasterise {s_raster:.2f} s; lighting + normal bake {s_light:.2f} s", flush=True)
        try:
            import embreex  # noqa: F401
        except ImportError:
            print("  occlusion: skipped (pip install '.[bake]')")
        else:
            size, k = args.occlusion_size, args.samples
            _, s_occ = _timed(bake, t.V, t.F, t.UV, size, layers=["occlusion"], normals=N, samples=k, **lay)
            print(f"  {size}^2, {k} rays a texel: occlusion bake {s_occ:.2f} s", flush=True)
        s_o3d = _open3d(t, args.size)
        print(f"  Open3D bake_vertex_attr_textures (normals, {args.size}^2): "
              + ("not installed" if s_o3d is None else f"{s_o3d:.2f} s"), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
