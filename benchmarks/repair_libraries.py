"""What the well-kept repair libraries do to the invalid shared meshes, next to conformap's repair.

Run: python benchmarks/repair_libraries.py

For each mesh of ``../shared/meshes/invalid`` (and a triangle soup of spot, every face with its
own three vertices, as STL files are) it prints, for conformap's ``repair_mesh`` and for each of
trimesh (merge, degenerate and duplicate faces, unreferenced vertices, winding), pymeshfix
(``clean_from_arrays``) and pymeshlab (duplicate vertices and faces, null faces, unreferenced
vertices, non-manifold edges and vertices) that is installed: seconds, vertices and faces out,
whether conformap's checks then pass (and the first problem left), and whether the output's
first vertices are still the input's (an index map back to the input exists only if so, or if
the library returns one; only conformap does). Nothing is asserted. The libraries are not
dependencies: ``pip install trimesh pymeshfix pymeshlab`` to compare.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from conformap import read_mesh, validate
from conformap.mesh.repair import repair_mesh

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "meshes"


def _trimesh(V, F):
    import trimesh

    m = trimesh.Trimesh(V, F, process=False)
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    trimesh.repair.fix_winding(m)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _pymeshfix(V, F):
    import pymeshfix

    return pymeshfix.clean_from_arrays(V, F)


def _pymeshlab(V, F):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(V, F))
    for f in ("meshing_remove_duplicate_vertices", "meshing_remove_duplicate_faces", "meshing_remove_null_faces",
              "meshing_remove_unreferenced_vertices", "meshing_repair_non_manifold_edges",
              "meshing_repair_non_manifold_vertices"):  # fmt: skip
        getattr(ms, f)()
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


def _conformap(V, F):
    W, G, _, _ = repair_mesh(V, F)
    return W, G


TOOLS = {"conformap": _conformap, "trimesh": _trimesh, "pymeshfix": _pymeshfix, "pymeshlab": _pymeshlab}


def meshes() -> dict:
    out = {}
    for p in sorted((SHARED / "invalid").glob("*.obj")):
        mf = read_mesh(p)
        out[p.stem] = (mf.V, mf.F)
    spot = read_mesh(ROOT / "tests" / "data" / "spot.obj")
    out["spot as a triangle soup"] = (spot.V[spot.F.ravel()], np.arange(3 * len(spot.F)).reshape(-1, 3))
    return out


def main() -> None:
    if not (SHARED / "invalid").is_dir():
        print(f"{SHARED / 'invalid'} not found: only the triangle soup is measured")
    for name, (V, F) in meshes().items():
        first = validate(V, F).problems
        print(f"{name}: {len(V)} vertices, {len(F)} faces; {first[0].error.__name__ if first else 'valid'}")
        for tool, run in TOOLS.items():
            try:
                t0 = time.perf_counter()
                W, G = run(np.array(V), np.array(F))
                dt = time.perf_counter() - t0
            except ImportError:
                print(f"  {tool:10s} not installed")
                continue
            rep = validate(W, G)
            left = "valid" if rep.valid else f"still {rep.problems[0].error.__name__}"
            k = min(len(W), len(V))
            order = "input's first vertices kept" if k and np.array_equal(W[:k], V[:k]) else "vertices reordered"
            if tool == "conformap":
                order = "index map returned (input order kept)"
            print(f"  {tool:10s} {dt:6.2f} s  {len(W):6d} vertices {len(G):6d} faces  {left:28s} {order}")


if __name__ == "__main__":
    main()
