"""Two versions of conformap side by side: the same maps from each, their figures and seconds.

Run: python benchmarks/compare.py BEFORE_SRC AFTER_SRC [--meshes NAME ...] [--presets fast,balanced,best]
     [--timed NAME ...] [--rounds N]

BEFORE_SRC and AFTER_SRC are the ``src`` folders of two checkouts (``git worktree add /tmp/before REV``).
Every mesh is mapped with every preset by each version in a process of its own; the table gives
each version's degree, flipped triangles, mean and worst corner error and the change of the mean,
with the peer's worst corner (LaPy's Choi-Lam-Lui map) where it installs. The ``--timed`` meshes
are mapped ``--rounds`` times more, the versions alternating, and their median map seconds are
compared (the machine's pace drifts: only alternated runs compare). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from speed import _peer, load  # (this folder is on sys.path when run as a script)

MESHES = [
    "armadillo", "brain_lh_white_fsaverage5", "brain_rh_white_pycortex_S1", "bumpy_cube", "bunny_closed",
    "cheburashka", "cube", "david_choi", "decimated_knight", "decimated_max", "elephant", "fandisk", "homer",
    "screwdriver", "spot", "vaselion_choi",
]  # fmt: skip


def worker(name: str, presets: list[str]) -> list[dict]:
    """The maps of one mesh by the conformap on this process's path."""
    import time

    import conformap

    conformap.sphere_map(*conformap.gallery.icosphere(2))  # (first-call costs, untimed)
    V, F = load(name)
    rows = []
    for preset in presets:
        if preset == "peer":
            try:
                import lapy  # noqa: F401
            except ImportError:
                continue
            from conformap import distortion

            t = time.perf_counter()
            try:
                S = _peer(V, F)  # (its zero-area check relaxed to exact zeros, as Choi's original behaves)
            except Exception:  # (the peer's own failure: no figures for it)
                continue
            seconds, d = time.perf_counter() - t, distortion.distortion_summary(V, S, F)
        else:
            t = time.perf_counter()
            m = conformap.sphere_map(V, F, quality=preset)
            seconds, d = time.perf_counter() - t, m.distortion()
        rows.append({"mesh": name, "preset": preset, "seconds": seconds, "degree": d["degree"],
                     "flipped": d["flipped"], "mean": d["angle_mean"], "max": d["angle_max"]})  # fmt: skip
    return rows


def run(src: str, name: str, presets: list[str]) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=src)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps([name, presets])]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout
    return json.loads(out.splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", nargs="?")
    ap.add_argument("after", nargs="?")
    ap.add_argument("--meshes", nargs="*", default=MESHES)
    ap.add_argument("--presets", default="fast,balanced,best")
    ap.add_argument("--timed", nargs="*", default=["brain_rh_white_pycortex_S1", "icosphere:7"])
    ap.add_argument("--timed-preset", default="balanced")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(*json.loads(args.worker))))
        return
    presets = args.presets.split(",")
    print("| mesh | preset | before: mean / max, flips | after: mean / max, flips | mean change | peer max |")
    print("|---|---|---|---|---|---|")
    for name in args.meshes:
        before = {r["preset"]: r for r in run(args.before, name, [*presets, "peer"])}
        after = {r["preset"]: r for r in run(args.after, name, presets)}
        for p in presets:
            b, a = before[p], after[p]
            peer = f"{before['peer']['max']:.1f}" if "peer" in before else ""
            cell = "{mean:.4f} / {max:.2f}, {flipped}, degree {degree:.6f}"
            print(f"| {name} | {p} | {cell.format(**b)} | {cell.format(**a)} | "
                  f"{100 * (a['mean'] / b['mean'] - 1):+.2f}% | {peer} |", flush=True)  # fmt: skip
    for name in args.timed:
        seconds = {"before": [], "after": []}
        for _ in range(args.rounds):
            for which, src in (("before", args.before), ("after", args.after)):
                seconds[which] += [run(src, name, [args.timed_preset])[0]["seconds"]]
        b, a = statistics.median(seconds["before"]), statistics.median(seconds["after"])
        print(f"{name} {args.timed_preset}: before {b:.2f} s, after {a:.2f} s ({a / b:.3f}x; "
              f"rounds {', '.join(f'{x:.2f}' for x in seconds['before'])} | "
              f"{', '.join(f'{x:.2f}' for x in seconds['after'])})", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
