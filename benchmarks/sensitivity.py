"""How much the default map moves when its start moves by rounding alone.

Run: python benchmarks/sensitivity.py [MESH ...] [--seeds 4] [--quality fast|balanced|best]

For each mesh the paper's map (the refinement's start) is perturbed by a few ulps (relative
4e-16 noise per coordinate, then renormalised, at each inverse projection; seed 0 unperturbed),
mapped with the default method and the given quality preset, and the mean corner-angle error,
the steps of each refinement pass and the spread ``(max - min) / min`` of the mean are printed.
Two implementations that differ only in rounding (another CPU, BLAS threads, an equivalent
formula) can differ by that much; a before/after
comparison of maps is meaningful only outside that band. Nothing is asserted.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import conformap
import conformap.maps.stages as stages

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"
DEFAULT = ["spot", "cheburashka", "screwdriver", "decimated_max", "decimated_knight"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", default=DEFAULT)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--quality", default="balanced", choices=("fast", "balanced", "best"))
    args = ap.parse_args()
    real = stages.inverse_stereographic
    print(f"{'mesh':18s} {'spread':>7s}  mean angle error (deg) per seed [steps per pass]")
    for name in args.meshes:
        path = SHARED / f"{name}.obj"
        if not path.exists():
            print(f"{name}: not found in {SHARED}, skipped")
            continue
        mf = conformap.read_mesh(path)
        mapper = conformap.SphereMapper(mf.V, mf.F)
        runs = []
        for seed in range(args.seeds):

            def perturbed(z, seed=seed):
                S = real(z)
                if seed:
                    S = S * (1 + 4e-16 * np.random.default_rng(seed).standard_normal(S.shape))
                    S /= np.linalg.norm(S, axis=1, keepdims=True)
                return S

            stages.inverse_stereographic = perturbed
            try:
                m = mapper.map(quality=args.quality)
            finally:
                stages.inverse_stereographic = real
            passes = [s.iterations for s in m.steps if s.iterations is not None]
            runs.append((m.distortion()["angle_mean"], passes))
        means = [r[0] for r in runs]
        spread = (max(means) - min(means)) / min(means)
        shown = "  ".join(f"{mean:.4f} {passes}" for mean, passes in runs)
        print(f"{name:18s} {spread:7.2%}  {shown}", flush=True)


if __name__ == "__main__":
    main()
