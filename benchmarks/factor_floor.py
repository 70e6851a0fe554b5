"""How fast can a map be on a large mesh? (issue 10's 1M-vertices-in-15-s target)

Run: python benchmarks/factor_floor.py [MESH ...]   (MESH as in speed.py; default bumpy:7,
bumpy:8 and subdivided:bumpy_cube:3: 164k, 655k, 1.28M vertices)

For each mesh this times what every conformal map here does at least once, each piece on its
own: the checks (``check_mesh``), the cotangent matrix in the edge pattern the factorisations
share, and a factorisation of it (one vertex grounded) with the Cholesky backend the map uses
(CHOLMOD where the ``fast`` extra is installed), in CHOLMOD's own order (AMD) and in the map's
nested-dissection order from 250k vertices (the order's time apart), with a two-column solve;
and, where pyamg is installed, what algebraic multigrid would take instead: a smoothed-aggregation
setup, one V-cycle and conjugate gradients to a relative residual of 1e-8 for one column.

It prints the floor under the ``fast`` preset with direct solves (checks, matrix, order, one
analysis and three numeric factorisations: the paper's map, the puncture correction and the
refinement's preconditioner, each of nearly the whole mesh), and with multigrid (checks,
matrix, three setups, the map's two solves and the correction's two, and the preconditioner's
V-cycles for its steps), before any refinement work, with the growth exponents of the pieces.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conformap.linalg.factor import SPDFactor, _grounded, from_lower_triangle
from conformap.linalg.laplacian import LowerPattern, cotangents  # noqa: E402
from conformap.maps.options import QUALITY_STEPS  # noqa: E402
from conformap.mesh.checks import check_mesh
from conformap.mesh.ordering import geometric_nested_dissection  # noqa: E402
from speed import load  # noqa: E402

#: Factorisations (or multigrid setups) of nearly the whole mesh in one ``fast`` map.
FAST_FACTORISATIONS = 3
#: The fast preset's refinement steps, three preconditioner columns each.
FAST_STEPS = QUALITY_STEPS["fast"]["angle"]


def _amg(G, rng) -> tuple[float, float, float, int] | None:
    """pyamg's setup, one V-cycle and CG to 1e-8 (one column) for the grounded matrix whose lower
    triangle is ``G``; None without pyamg."""
    try:
        import pyamg
    except ImportError:
        return None
    A = from_lower_triangle(G)
    t0 = time.perf_counter()
    ml = pyamg.smoothed_aggregation_solver(A, symmetry="hermitian", max_coarse=500)
    t1 = time.perf_counter()
    b = rng.normal(size=A.shape[0])
    b -= b.mean()
    ml.aspreconditioner(cycle="V") @ b
    t2 = time.perf_counter()
    res: list[float] = []
    ml.solve(b, tol=1e-8, accel="cg", residuals=res, maxiter=200)
    return t1 - t0, t2 - t1, time.perf_counter() - t2, len(res) - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", default=["bumpy:7", "bumpy:8", "subdivided:bumpy_cube:3"])
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    cotangents(*load("bumpy:6"))  # (numba's loading, where the fast extra is installed, not in the first row)
    rows = []
    head = (
        f"{'mesh':26s} {'vertices':>9} {'checks':>7} {'matrix':>7} {'AMD fac':>8} {'order':>6} {'ND fac':>7} "
        f"{'num':>6} {'solve2':>7} {'AMG set':>8} {'Vcycle':>7} {'CG 1e-8':>8}"
    )
    print(head)
    for spec in args.meshes:
        V, F = load(spec)
        n = len(V)
        t0 = time.perf_counter()
        check_mesh(V, F)
        t1 = time.perf_counter()
        L = LowerPattern(F, n).lower(0.5 * cotangents(V, F))
        from_lower_triangle(L)  # (the map builds the full D too: timed with the matrix)
        t2 = time.perf_counter()
        G = _grounded(L)
        amd = SPDFactor.from_lower(G, "the cotangent matrix")
        t3 = time.perf_counter()
        del amd
        P = LowerPattern(F, n)
        t4 = time.perf_counter()
        order = geometric_nested_dissection(V, P.indptr, P.indices)
        t5 = time.perf_counter()
        nd = SPDFactor.from_lower(G, "the cotangent matrix", order=order)
        t6 = time.perf_counter()
        nd.refactor_lower(G)
        t7 = time.perf_counter()
        nd.solve(rng.normal(size=(n, 2)))
        t8 = time.perf_counter()
        del nd
        amg = _amg(G, rng)
        row = dict(n=n, checks=t1 - t0, matrix=t2 - t1, amd=t3 - t2, order=t5 - t4, nd=t6 - t5, num=t7 - t6,
                   solve=t8 - t7, amg=amg)  # fmt: skip
        rows.append(row)
        a = "" if amg is None else f"{amg[0]:8.2f} {amg[1]:7.3f} {amg[2]:8.2f} ({amg[3]} its)"
        print(
            f"{spec:26s} {n:9d} {row['checks']:7.2f} {row['matrix']:7.2f} {row['amd']:8.2f} {row['order']:6.2f} "
            f"{row['nd']:7.2f} {row['num']:6.2f} {row['solve']:7.2f} {a}",
            flush=True,
        )
    print()
    for r in rows:
        base = r["checks"] + r["matrix"]
        direct = base + r["order"] + r["nd"] + (FAST_FACTORISATIONS - 1) * r["num"] + 2 * r["solve"]
        line = f"{r['n']:9d} vertices: fast's floor with direct solves {direct:6.1f} s"
        if r["amg"] is not None:
            setup, vcycle, cg, _ = r["amg"]
            multigrid = base + FAST_FACTORISATIONS * setup + 4 * cg + 3 * FAST_STEPS * vcycle
            line += f", with multigrid {multigrid:6.1f} s"
        print(line + " (before the refinement's own work)")
    if len(rows) >= 2:
        logn = np.log([r["n"] for r in rows])
        for key in ("checks", "matrix", "nd", "num"):
            slope = np.polyfit(logn, np.log([r[key] for r in rows]), 1)[0]
            print(f"growth exponent of {key}: {slope:.2f}")


if __name__ == "__main__":
    main()
