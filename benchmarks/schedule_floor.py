"""The cheapest refinement schedule that keeps a preset's accuracy, against the time the speed issue allows.

The speed issue (10) asks ``balanced`` for at most 3x the peer's map time on every shared mesh
while keeping its angle mean within 3% of the earlier default (the 250-step map of releases
before the presets), at most 0.95x the peer's mean and its worst corner at most the peer's; and
``fast`` for at most 0.5x the peer's time on the brain with its mean and worst corner at most the
peer's. A map is some fixed work (the factorisations, the correction, the gauge) and then its
refinement steps. This benchmark asks how few steps would do: for each mesh it times
``sphere_map`` with every schedule of a grid (``balanced``: angle steps, then mean-error steps, the
gauge's pass as in ``balanced``; ``fast``: its one angle pass of 1-10 steps), keeps those that meet
the preset's accuracy conditions with degree +1 and no flipped triangle, and prints the quickest
of them against the peer's time. Where even that one takes longer than the issue allows, no
schedule of these passes meets both: the target is out of reach for this refinement (the steps
themselves would have to be cheaper, or fewer for the same accuracy).

Run: python benchmarks/schedule_floor.py [MESH ...] [--preset balanced|fast] [--repeat 3]
[--angle 3,5,10,15,20] [--mean 0,5,10,15,20]
(default: balanced on the shared meshes up to 35k vertices; the peer is LaPy's Choi-Lam-Lui map
with the exact-zero checks, as benchmarks/speed.py runs it). The brain, with a coarser grid:
``python benchmarks/schedule_floor.py brain_rh_white_pycortex_S1 --repeat 1 --angle 10,15,20 --mean 5,10,15,20``
and ``python benchmarks/schedule_floor.py brain_rh_white_pycortex_S1 --preset fast --repeat 1``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from speed import SHARED, _peer  # noqa: E402  (the peer exactly as speed.py runs it)

#: The earlier default's angle mean (degrees): ``sphere_map(V, F)`` of commit 2cd49e3^ (250 steps,
#: before the presets), measured 2026-12-21 on the shared meshes (armadillo, vaselion_choi, the
#: 151k-vertex brain and the 8-vertex cube from the README of 2cd49e3, whose commit compared them).
EARLIER_DEFAULT = {
    "spot": 2.9667, "brain_lh_white_fsaverage5": 1.7568, "bunny_closed": 2.3448, "elephant": 2.4345,
    "fandisk": 1.2428, "decimated_knight": 15.6634, "screwdriver": 2.4517, "cheburashka": 2.3156,
    "homer": 2.7888, "david_choi": 0.8152, "bumpy_cube": 0.5009, "decimated_max": 1.6635,
    "armadillo": 1.74, "vaselion_choi": 0.97, "cube": 0.49, "brain_rh_white_pycortex_S1": 1.07,
}  # fmt: skip
#: The schedules tried: angle steps by mean-error steps (balanced's own, 20 and 20, among them);
#: fast's one pass of 1 to 10 steps.
ANGLE = (3, 5, 10, 15, 20)
MEAN = (0, 5, 10, 15, 20)
FAST = tuple(range(1, 11))
#: The time each preset may take, in peer map times (issue 10).
ALLOWED = {"balanced": 3.0, "fast": 0.5}
SMALL = 35_000


def _timed(fn, repeat: int):
    fn()  # (warm: the first call of a process pays for imports and caches)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def run(mesh: str, repeat: int, preset: str = "balanced", angle=ANGLE, mean=MEAN) -> dict:
    import conformap
    from conformap.maps import options
    from conformap.mesh.distortion import distortion_summary

    mf = conformap.read_mesh(Path(os.environ.get("CONFORMAP_SHARED_MESHES", SHARED)) / f"{mesh}.obj")
    V, F = mf.V, mf.F
    t_peer, S = _timed(lambda: _peer(V, F), repeat)
    d = distortion_summary(V, S, F)
    peer_mean, peer_max = float(d["angle_mean"]), float(d["angle_max"])
    bound = min(1.03 * EARLIER_DEFAULT[mesh], 0.95 * peer_mean) if preset == "balanced" else peer_mean
    saved = dict(options.QUALITY_STEPS[preset])
    grid = [(a, b) for a in angle for b in mean] if preset == "balanced" else [(a, 0) for a in angle]
    rows = []
    try:
        for a, b in grid:
            steps = {"angle": a, "mean-error": b} if preset == "balanced" else {"angle": a}
            options.QUALITY_STEPS[preset] = {**saved, **steps}
            t, m = _timed(lambda: conformap.sphere_map(V, F, quality=preset), repeat)
            d = distortion_summary(V, m.S, F)
            ok = (d["angle_mean"] <= bound and d["angle_max"] <= peer_max and d["flipped"] == 0
                  and abs(d["degree"] - 1) < 1e-6)  # fmt: skip
            rows.append((a, b, t, float(d["angle_mean"]), float(d["angle_max"]), bool(ok)))
    finally:
        options.QUALITY_STEPS[preset] = saved
    good = [r for r in rows if r[5]]
    best = min(good, key=lambda r: r[2]) if good else None
    own = next((r for r in rows if (r[0], r[1]) == (saved["angle"], saved.get("mean-error", 0))), None)
    return {"mesh": mesh, "vertices": len(V), "peer": (t_peer, peer_mean, peer_max), "bound": bound,
            "own": own, "best": best, "rows": rows}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*")
    ap.add_argument("--preset", choices=sorted(ALLOWED), default="balanced")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--angle", help="angle steps to try (default 3,5,10,15,20; fast: 1,...,10)")
    ap.add_argument("--mean", default=",".join(map(str, MEAN)), help="mean-error steps to try (balanced)")
    args = ap.parse_args(argv)
    angle = args.angle or ",".join(map(str, ANGLE if args.preset == "balanced" else FAST))
    grid = [int(x) for x in angle.split(",")], [int(x) for x in args.mean.split(",")]
    meshes = args.meshes
    if not meshes:
        import conformap

        meshes = [m for m in EARLIER_DEFAULT if (Path(SHARED) / f"{m}.obj").exists()
                  and len(conformap.read_mesh(Path(SHARED) / f"{m}.obj").V) <= SMALL]  # fmt: skip
    allowed = ALLOWED[args.preset]
    print(f"{args.preset}: the quickest schedule keeping its accuracy, against {allowed:g}x the peer's map time")
    print(f"{'mesh':28s} {'peer s':>7s} {'mean bound':>10s} {args.preset + ' s':>10s} {'x peer':>6s} "
          f"{'cheapest (angle+mean)':>22s} {'s':>6s} {'x peer':>6s}  mean / max  {'within':>6s}")  # fmt: skip
    for mesh in meshes:
        r = run(mesh, args.repeat, args.preset, *grid)
        t_peer = r["peer"][0]
        own, best = r["own"], r["best"]
        cheap = f"{'none meets it':>22s}"
        if best:
            a, b, t, mean, worst, _ = best
            within = "yes" if t <= allowed * t_peer else "no"
            cheap = f"{a:>3d} + {b:<3d}{'':14s} {t:6.3f} {t / t_peer:6.1f}  {mean:.3f} / {worst:.1f}  {within:>6s}"
        mine = f"{own[2]:10.3f} {own[2] / t_peer:6.1f}" if own else f"{'(not in the grid)':>17s}"
        print(f"{mesh:28s} {t_peer:7.3f} {r['bound']:10.3f} {mine} {cheap}", flush=True)
    bound = ("the smaller of 1.03x the earlier default's mean and 0.95x the peer's" if args.preset == "balanced"
             else "the peer's mean")  # fmt: skip
    print(
        f"(seconds: median of the map call in one process after a warm-up; 'mean bound': {bound}; a schedule "
        "meets the accuracy with its mean at most that, its max at most the peer's, no flipped triangle and "
        f"degree +1; 'within': whether the quickest of them takes at most {allowed:g}x the peer's time)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
