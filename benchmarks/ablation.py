"""Each heuristic of the descent switched off in turn: does it earn its place?

Run: python benchmarks/ablation.py [--meshes NAME ...] [--presets fast,balanced] [--only NAME ...] [--write]

For every heuristic below, the shared meshes (and generated ones nothing was tuned on: a bumpy
sphere with needle triangles, minimum angle under 0.1 degree and edge ratios over 200, one with
slivers, corners over 179 degrees, and a folded cortex-like surface) are mapped with the heuristic
and without it, alternately in one process per heuristic (the module constant that switches it off
is set for each map), for each preset. Printed per heuristic and preset: the largest rise of a mean
angle error when it is off, the meshes whose worst corner then exceeds the peer's (LaPy's
Choi-Lam-Lui map) and the time ratio (sum of map seconds off / on), with a verdict: ``keep`` where
switching it off raises some mean by more than 1%, puts a worst corner above the peer's or costs
more than 5% of time; else ``remove``. ``--write`` puts the table into
docs/tuning.md between its ``ablation`` markers. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[1] / "shared" / "meshes"
TUNING = HERE.parent / "docs" / "tuning.md"
MESHES = [
    "armadillo", "brain_lh_white_fsaverage5", "brain_rh_white_pycortex_S1", "bumpy_cube", "bunny_closed",
    "cheburashka", "cube", "david_choi", "decimated_knight", "decimated_max", "elephant", "fandisk", "homer",
    "screwdriver", "spot", "vaselion_choi", "gen:needles", "gen:slivers", "gen:folded",
]  # fmt: skip

#: Each map is made this many times with the heuristic and without it, alternately (the least seconds kept).
ROUNDS = 2
#: name: (module, constant, the value that switches the heuristic off, what it does): the heuristics
#: of the descent that earned their place (docs/tuning.md has the rows of those that did not and went).
HEURISTICS = {
    "bb1 rerun": ("conformap.refine.descent", "BB1_RETRY_MAX", -1, "a short bb1 run stopping early rerun with bb2"),
    "tiny-step switch": ("conformap.refine.descent", "TINY_RUN", 10**9, "bb1 goes on as bb2 after tiny steps"),
    "frozen corners": ("conformap.refine.descent", "FREEZE_ROUNDS", 0, "a blocked step retried with blockers held"),
    "plain steps first": ("conformap.refine.descent", "QN_SWITCH", math.inf, "plain steps until one gains < 1%"),
    "fast's plain cap": ("conformap.maps.sphere", "QUALITY_MAX_PLAIN", {}, "fast takes at most 3 plain steps"),
    "worst-corner polish": ("conformap.maps.sphere", "POLISH_STEPS", 0, "the worst corners' patches refined alone"),
}


def needles(subdivisions: int = 4, t: float = 1e-3):
    """A bumpy sphere whose every other edge (no two in one face) is split at ``t`` of its length:
    each split leaves two needle triangles (a corner of about ``t`` radians, an edge ratio ``1 / t``)."""
    import conformap

    V, F = conformap.gallery.bumpy_sphere(subdivisions)
    used = np.zeros(len(F), dtype=bool)
    faces_of: dict[tuple[int, int], int] = {}
    for f, tri in enumerate(F):
        for k in range(3):
            faces_of[(int(tri[k]), int(tri[(k + 1) % 3]))] = f
    V, F, out = list(V), F.tolist(), []
    for (a, b), f in list(faces_of.items()):
        g = faces_of.get((b, a))
        if a > b or g is None or used[f] or used[g]:
            continue
        used[f] = used[g] = True
        p = len(V)
        V.append((1 - t) * V[a] + t * V[b])
        c = next(v for v in F[f] if v not in (a, b))
        d = next(v for v in F[g] if v not in (a, b))
        out += [[a, p, c], [p, b, c], [b, p, d], [p, a, d]]
    out += [F[f] for f in range(len(F)) if not used[f]]
    return np.array(V), np.array(out)


def slivers(subdivisions: int = 3, count: int = 150, t: float = 0.002, seed: int = 3):
    """A bumpy sphere with ``count`` faces split 1-to-3 at a point next to one edge: two slivers each
    (a corner of over 179 degrees), where the paper's map folds."""
    import conformap

    V, F = conformap.gallery.bumpy_sphere(subdivisions)
    chosen = set(np.random.default_rng(seed).choice(len(F), count, replace=False).tolist())
    V, out = list(V), []
    for f, (a, b, c) in enumerate(F):
        if f not in chosen:
            out.append([a, b, c])
            continue
        V.append((0.5 - t / 2) * V[a] + (0.5 - t / 2) * V[b] + t * V[c])
        out += [[a, b, len(V) - 1], [b, c, len(V) - 1], [c, a, len(V) - 1]]
    return np.array(V), np.array(out)


def load(name: str):
    import conformap

    if name == "gen:needles":
        return needles()
    if name == "gen:slivers":
        return slivers()
    if name == "gen:folded":
        return conformap.gallery.brain_like(6, folds=14.0, depth=0.12)
    mf = conformap.read_mesh(SHARED / f"{name}.obj")
    return mf.V, mf.F


def _row(mesh, preset, seconds, V, S, F) -> dict:
    from conformap.mesh.distortion import distortion_summary

    d = distortion_summary(V, S, F)
    return {"mesh": mesh, "preset": preset, "seconds": seconds, "degree": d["degree"], "flipped": d["flipped"],
            "mean": d["angle_mean"], "max": d["angle_max"]}  # fmt: skip


def _peer(V, F):
    from lapy import TriaMesh
    from lapy.conformal import spherical_conformal_map

    return spherical_conformal_map(TriaMesh(V, F))


def worker(heuristic: str | None, meshes: list[str], presets: list[str]) -> list[dict]:
    """Every map of one configuration in this process, one row per mesh and preset. With a
    ``heuristic``, each map is made with it and without it in turn (``ROUNDS`` times, the least
    seconds kept), so that the two times are measured side by side; without one, the peer's."""
    import importlib

    import conformap

    conformap.sphere_map(*conformap.gallery.icosphere(2))  # (the process's first-call costs, untimed)
    rows = []
    for mesh in meshes:
        V, F = load(mesh)
        if heuristic is None:
            try:
                t = time.perf_counter()
                S = _peer(V, F)
                rows.append(_row(mesh, "peer", time.perf_counter() - t, V, S, F))
            except Exception as exc:  # (the peer's own failures are reported, not fatal; ImportError too)
                rows.append({"mesh": mesh, "preset": "peer", "error": repr(exc)})
            continue
        module, name, off, _ = HEURISTICS[heuristic]
        module = importlib.import_module(module)
        on = getattr(module, name)
        for preset in presets:
            best = {}
            for _ in range(ROUNDS):
                for state, value in (("on", on), ("off", off)):
                    setattr(module, name, value)
                    t = time.perf_counter()
                    S = conformap.sphere_map(V, F, quality=preset).S
                    seconds = time.perf_counter() - t
                    if state not in best or seconds < best[state][0]:
                        best[state] = (seconds, S)
            setattr(module, name, on)
            row = _row(mesh, preset, best["off"][0], V, best["off"][1], F)
            row["on"] = _row(mesh, preset, best["on"][0], V, best["on"][1], F)
            rows.append(row)
    return rows


def run(heuristic: str | None, meshes: list[str], presets: list[str]) -> list[dict]:
    cmd = [sys.executable, __file__, "--worker", json.dumps([heuristic, meshes, presets])]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.splitlines()[-1])


def verdicts(off: dict[str, list[dict]], peer: dict[str, float], presets: list[str]) -> list[dict]:
    """One row per heuristic and preset: worst mean rise, worst corners above the peer's, time ratio."""
    table = []
    for name, rows in off.items():
        for preset in presets:
            pairs = [(r["on"], r) for r in rows if r["preset"] == preset]
            rise = max(pairs, key=lambda p: p[1]["mean"] / p[0]["mean"])
            above = [b["mesh"] for a, b in pairs if b["max"] > peer.get(b["mesh"], math.inf) >= a["max"]]
            broken = [b["mesh"] for _, b in pairs if b["flipped"] or abs(b["degree"] - 1) > 1e-6]
            changed = sum(abs(b["mean"] - a["mean"]) > 1e-12 * a["mean"] or b["max"] != a["max"] for a, b in pairs)
            ratio = sum(b["seconds"] for _, b in pairs) / sum(a["seconds"] for a, _ in pairs)
            worse = rise[1]["mean"] / rise[0]["mean"] - 1
            keep = worse > 0.01 or above or broken or ratio > 1.05
            table.append({"heuristic": name, "preset": preset, "mean_rise": worse, "at": rise[0]["mesh"],
                          "above_peer": above, "broken": broken, "changed": changed, "time_ratio": ratio,
                          "verdict": "keep" if keep else "remove"})  # fmt: skip
    return table


def markdown(table: list[dict], meshes: list[str]) -> str:
    what = {k: v for k, (_, _, _, v) in HEURISTICS.items()}
    const = {k: f"`{m.rsplit('.', 1)[1]}.{c}` off: `{o!r}`" for k, (m, c, o, _) in HEURISTICS.items()}
    lines = [
        "",
        f"Measured by `python benchmarks/ablation.py` on {len(meshes)} meshes (the shared ones and three",
        "generated: needle triangles, slivers, a folded cortex-like surface); each heuristic switched off alone.",
        "Mean rise: the largest relative rise of a mesh's mean angle error without it (negative: every",
        "mesh did as well or better); changed: meshes whose map changed at all; above peer: meshes whose",
        "worst corner then exceeds LaPy's; time: the map seconds off / on, side by side in one process.",
        "",
        "| heuristic | what it does | switched off by | preset | changed | mean rise | above peer | time | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        above = ", ".join(r["above_peer"] + [f"{m} (flips)" for m in r["broken"]]) or "none"
        lines.append(
            f"| {r['heuristic']} | {what[r['heuristic']]} | {const[r['heuristic']]} | {r['preset']} | {r['changed']} | "
            f"{100 * r['mean_rise']:+.2f}% ({r['at']}) | {above} | {r['time_ratio']:.2f}x | {r['verdict']} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", nargs="*", default=MESHES)
    ap.add_argument("--presets", default="fast,balanced")
    ap.add_argument("--only", nargs="*", default=list(HEURISTICS), help="heuristics to switch off")
    ap.add_argument("--write", action="store_true", help=f"write the table into {TUNING.name}")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(*json.loads(args.worker))))
        return
    presets = args.presets.split(",")
    t0 = time.perf_counter()
    base = run(None, args.meshes, presets)
    peer = {r["mesh"]: r["max"] for r in base if "max" in r}
    off = {}
    for name in args.only:
        off[name] = run(name, args.meshes, presets)
        print(f"[{time.perf_counter() - t0:6.0f} s] {name}: done", flush=True)
    table = verdicts(off, peer, presets)
    text = markdown(table, args.meshes)
    print(text)
    (HERE / "ablation.json").write_text(json.dumps({"peer": base, "off": off}, indent=1) + "\n")
    if args.write:
        page = TUNING.read_text()
        block = f"<!-- ablation -->{text}<!-- /ablation -->"
        TUNING.write_text(re.sub(r"<!-- ablation -->.*?<!-- /ablation -->", lambda m: block, page, flags=re.S))
        print(f"wrote {TUNING}")


if __name__ == "__main__":
    main()
