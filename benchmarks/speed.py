"""Timings of conformap's sphere map, side by side with LaPy's spherical_conformal_map.

Run: python benchmarks/speed.py [--repeat 3] [--no-shared]

Prints one row per mesh: vertices, conformap direct and cg (total seconds incl. validation,
best of --repeat), cg iterations, max |S_direct - S_cg|, and LaPy 1.7 (Choi-Lam-Lui, its own
two-step method, not the same map) where `pip install lapy` has been done. The 10k-vertex
generated mesh is the issue's "well under a second" target. Nothing here is asserted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import conformap

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"


def best_of(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def lapy_time(V, F, repeat):
    try:
        from lapy import TriaMesh
        from lapy.conformal import spherical_conformal_map
    except ImportError:
        return "not installed"
    try:
        t, _ = best_of(lambda: spherical_conformal_map(TriaMesh(V, F)), repeat)
        return f"{t:.3f}"
    except Exception as exc:  # LaPy raises on many real meshes; say which
        return f"{type(exc).__name__}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-shared", action="store_true", help="generated meshes only")
    args = ap.parse_args(argv)

    meshes = [
        ("gallery.bumpy_sphere(5)", *conformap.gallery.bumpy_sphere(5)),
        ("gallery.icosphere(6)", *conformap.gallery.icosphere(6)),
    ]
    if not args.no_shared and SHARED.is_dir():
        for p in sorted(SHARED.glob("*.obj")):
            mf = conformap.read_mesh(p)
            meshes.append((p.stem, mf.V, mf.F))
    elif not args.no_shared:
        print(f"# {SHARED} not found: generated meshes only", file=sys.stderr)

    cols = [("mesh", 28), ("vertices", 9), ("direct s", 9), ("cg s", 8), ("cg its", 11), ("|dS| max", 9)]
    cols += [("flips", 6), ("LaPy s", 18)]
    head = " ".join(f"{c:<{w}s}" if i == 0 else f"{c:>{w}s}" for i, (c, w) in enumerate(cols))
    print(head)
    print("-" * len(head))
    for name, V, F in meshes:
        td, md = best_of(lambda V=V, F=F: conformap.sphere_map(V, F), args.repeat)
        tc, mc = best_of(lambda V=V, F=F: conformap.sphere_map(V, F, solver="cg"), 1)
        its = "+".join(map(str, mc.solve.iterations))
        ds = np.abs(md.S - mc.S).max()
        flips = md.distortion()["flipped"]
        lapy = lapy_time(V, F, args.repeat)
        print(f"{name:28s} {len(V):9d} {td:9.3f} {tc:8.3f} {its:>11s} {ds:9.1e} {flips:6d} {lapy:>18s}", flush=True)


if __name__ == "__main__":
    main()
