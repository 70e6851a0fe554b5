"""Disk and plane maps of open surfaces: conformap against Tutte's embedding and libigl, side by side.

Run: python benchmarks/disk.py [--quick]

For each open surface (generated disks, and where ../shared is there, bunny_open with all but
its largest hole closed) it prints seconds, flipped triangles, the mean and maximum corner-angle
error (degrees) and the mean |log area ratio| of:

* conformap's disk map (boundary sliding on the circle, and held at arc length) and plane map;
* Tutte's embedding (uniform weights, boundary by arc length: the classic flip-free disk map);
* libigl's harmonic map onto the circle (cotangent weights) and its LSCM, if libigl is installed
  (``pip install libigl``; a benchmark-only peer).

Nothing is asserted (the tests check the properties).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from conformap import disk_map, gallery, read_mesh
from conformap.maps.disk import tutte_map
from conformap.mesh.distortion import planar_summary
from conformap.mesh.prepare import pieces
from conformap.mesh.topology import boundary_loops

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"


def meshes(quick: bool) -> dict:
    out = {
        "face_patch(40)": gallery.face_patch(40),
        "hemisphere(4)": gallery.hemisphere(4),
        "strip(10 x 1)": gallery.strip(),
    }
    if not quick:
        out["face_patch(160)"] = gallery.face_patch(160)
    bunny = SHARED / "invalid" / "bunny_open.obj"
    if bunny.exists():
        mf = read_mesh(bunny)
        (p,) = pieces(mf.V, mf.F, fill=True, keep_loops=1)
        out["bunny_open (largest hole)"] = (p.V, p.F)
    return out


def _row(name: str, seconds: float, d: dict) -> str:
    return (f"  {name:28s} {seconds:7.2f} s  flipped {d['flipped']:5d}  angle mean {d['angle_mean']:7.3f}  "
            f"max {d['angle_max']:7.2f}  |log area| {d['log_area_mean_abs']:.3f}")  # fmt: skip


def _timed(f, *args, **kw):
    t0 = time.perf_counter()
    w = f(*args, **kw)
    return w, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="leave out the largest generated mesh")
    args = ap.parse_args()
    try:
        import igl
    except ImportError:
        igl = None
    for name, (V, F) in meshes(args.quick).items():
        V, F = np.ascontiguousarray(V, float), np.ascontiguousarray(F, np.int64)
        loop = boundary_loops(F)[0]
        print(f"{name}: {len(V)} vertices, {len(F)} faces, {len(loop)} boundary vertices")
        for label, kw in (("conformap disk (conformal)", {}), ("conformap disk (arclength)", {"boundary": "arclength"}),
                          ("conformap plane", {"target": "plane"})):  # fmt: skip
            m, t = _timed(disk_map, V, F, **kw)
            print(_row(label, t, m.distortion()))
        w, t = _timed(tutte_map, V, F, loop)
        print(_row("Tutte (uniform weights)", t, planar_summary(V, w, F, loop, circle=True)))
        if igl is None:
            print("  (libigl not installed: pip install libigl)")
            continue
        bnd = igl.boundary_loop(F)
        bnd_uv = igl.map_vertices_to_circle(V, bnd)
        uv, t = _timed(igl.harmonic, V, F, bnd, bnd_uv, 1)
        w = uv[:, 0] + 1j * uv[:, 1]
        print(_row("libigl harmonic (cotangent)", t, planar_summary(V, w, F, np.asarray(bnd), circle=True)))
        pins = np.array([bnd[0], bnd[len(bnd) // 2]])
        res, t = _timed(igl.lscm, V, F, pins, np.array([[0.0, 0.0], [1.0, 0.0]]))
        uv = res[0] if isinstance(res, tuple) and len(res) == 2 and not np.isscalar(res[0]) else res
        uv = uv[1] if isinstance(uv, tuple) else uv
        w = uv[:, 0] + 1j * uv[:, 1]
        d = planar_summary(V, w, F, np.asarray(bnd))
        if d["degree"] < 0:  # (libigl's orientation convention may differ: compare like with like)
            d = planar_summary(V, w.conjugate(), F, np.asarray(bnd))
        print(_row("libigl LSCM", t, d))


if __name__ == "__main__":
    main()
