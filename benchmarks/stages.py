"""Seconds per stage of the default map (and the paper's), from the typed Step records, side by side with LaPy.

Run: python benchmarks/stages.py [MESH ...] [--normalize angle|median|area] [--north V]

MESH is a name in ../shared/meshes (e.g. spot, david_choi, brain_rh_white_pycortex_S1) or a
built-in ``icosphere:K`` / ``bumpy:K`` (10 * 4^K + 2 vertices). Default: bumpy:5 (10k vertices),
david_choi (11k), vaselion_choi (31k), brain_rh_white_pycortex_S1 (151k, where ../shared is).
Prints one row per stage that ran (validate, laplacian and factor first), its seconds and its
share of the total, then the total and LaPy 1.7's spherical_conformal_map on the same mesh
(``pip install lapy``). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import conformap

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"
DEFAULT = ["bumpy:5", "david_choi", "vaselion_choi", "brain_rh_white_pycortex_S1"]


def load(name: str):
    if ":" in name:
        kind, k = name.split(":")
        return {"icosphere": conformap.gallery.icosphere, "bumpy": conformap.gallery.bumpy_sphere}[kind](int(k))
    mf = conformap.read_mesh(SHARED / f"{name}.obj")
    return mf.V, mf.F


def lapy_seconds(V, F) -> str:
    try:
        from lapy import TriaMesh
        from lapy.conformal import spherical_conformal_map
    except ImportError:
        return "not installed"
    t = time.perf_counter()
    try:
        spherical_conformal_map(TriaMesh(V, F))
    except Exception as exc:  # LaPy refuses some meshes; say so
        return f"raised {type(exc).__name__}"
    return f"{time.perf_counter() - t:.3f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", default=DEFAULT)
    ap.add_argument("--normalize", choices=("angle", "median", "area"))
    ap.add_argument("--north", type=int)
    args = ap.parse_args()
    for name in args.meshes:
        if ":" not in name and not (SHARED / f"{name}.obj").exists():
            print(f"{name}: not found in {SHARED}, skipped")
            continue
        V, F = load(name)
        mapper = conformap.SphereMapper(V, F)
        for method in ("paper", "conformal"):
            m = mapper.map(method=method, normalize=args.normalize, north=args.north)
            rows = [(k, mapper.timings[k], "") for k in ("validate", "laplacian", "factor")]
            rows += [(s.name, s.seconds, "" if s.iterations is None else f"{s.iterations} steps") for s in m.steps]
            total = sum(r[1] for r in rows)
            print(f"\n{name}: {len(V)} vertices, {len(F)} faces, method {method}, normalize {m.normalize}")
            for stage, sec, note in rows:
                print(f"  {stage:38s} {sec:9.3f} s  {100 * sec / total:5.1f}%  {note}")
            d = m.distortion()
            print(f"  {'total':38s} {total:9.3f} s   angle mean {d['angle_mean']:.3f} deg, flipped {d['flipped']}")
        print(f"  LaPy spherical_conformal_map: {lapy_seconds(V, F)}")


if __name__ == "__main__":
    main()
