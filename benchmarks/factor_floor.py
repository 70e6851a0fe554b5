"""How fast can a map with direct factorisations be on a large mesh? (issue 10's 1M-in-15-s target)

Run: python benchmarks/factor_floor.py [K ...]

For the generated bumpy spheres ``bumpy_sphere(K)`` (10 * 4^K + 2 vertices; default K = 7, 8, 9:
164k, 655k, 2.6M) this times what every conformal map here does at least once: factorising
the mesh's cotangent matrix (one vertex grounded) with the Cholesky backend the map uses
(CHOLMOD where the ``fast`` extra is installed: analysis and numeric factorisation, the
conversions included) and one two-column solve. It fits the growth exponent of the
factorisation over the sizes run and prints what three factorisations (the ``fast`` preset's:
the paper's map, the puncture correction's Dirichlet block, the refinement's preconditioner,
each of nearly the whole mesh) cost at 1M vertices by that fit: a floor under ``fast`` at that
size before any other stage, as long as every solve is a direct one. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import conformap
from conformap.laplacian import cotangent_laplacian
from conformap.solve import SPDFactor

#: Factorisations of nearly the whole mesh in one ``fast`` map.
FAST_FACTORISATIONS = 3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sizes", nargs="*", type=int, default=[7, 8, 9], help="K of bumpy_sphere(K)")
    args = ap.parse_args()
    rows = []
    print(f"{'vertices':>9} {'backend':>8} {'factor s':>9} {'solve s':>8}")
    for k in args.sizes:
        V, F = conformap.gallery.bumpy_sphere(k)
        A = cotangent_laplacian(V, F).tocsr()[1:][:, 1:]
        t0 = time.perf_counter()
        factor = SPDFactor(A, "the cotangent matrix")
        t1 = time.perf_counter()
        factor.solve(np.random.default_rng(0).normal(size=(A.shape[0], 2)))
        t2 = time.perf_counter()
        rows.append((len(V), t1 - t0))
        print(f"{len(V):9d} {factor.backend:>8} {t1 - t0:9.2f} {t2 - t1:8.2f}", flush=True)
        del factor, A, V, F
    if len(rows) >= 2:
        n, s = np.log([r[0] for r in rows]), np.log([r[1] for r in rows])
        slope, intercept = np.polyfit(n, s, 1)
        at_1m = float(np.exp(intercept + slope * np.log(1e6)))
        print(f"growth exponent of one factorisation: {slope:.2f}")
        print(
            f"at 1M vertices (fit): one factorisation {at_1m:.1f} s; the fast preset's {FAST_FACTORISATIONS}: "
            f"{FAST_FACTORISATIONS * at_1m:.1f} s before any other stage"
        )


if __name__ == "__main__":
    main()
