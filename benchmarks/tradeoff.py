"""Angle against area and length on the shared meshes: the conformal map, the anchors, and what
the refinement's area term reaches from the conformal map (the measurements issue 38 plans on).

Run: python benchmarks/tradeoff.py [MESH ...] [--weights 1,10,100] [--iterations N] [--json F]
     [--plot PREFIX]
     python benchmarks/tradeoff.py --table F.json [G.json ...] [--plot PREFIX]   (the documentation's
     tables and plots: the runs' rows merged, a later file's row replacing an earlier one's; the
     fixed-weight rows go to a table of their own, the least angle error they reach at half the
     conformal map's area error)

MESH is a name in ../shared/meshes or ``icosphere:K`` (``speed.load``; default: spot,
screwdriver, elephant, homer, armadillo, bunny_closed, brain_lh_white_fsaverage5). Per mesh, one
row each:

* ``conformal``: ``sphere_map(V, F)`` (balanced), the map ``balance=0`` must stay;
* ``cll+moebius``: Choi-Lam-Lui's map with its Moebius area correction as LaPy 1.7 runs them
  (``pip install lapy``; skipped without it), the anchor the trade-off curve must pass below;
* ``trade wW`` (``--weights``): :func:`conformap.refine.trade_angle_for_area` from the conformal
  map with the weights (angle 1, area W) held, up to ``--iterations`` steps: the front the
  trade's own energy gives, each point the least of angle plus W times area it reaches;
* ``balance B``: ``sphere_map(V, F, balance=B)`` (``--balances``), the map ``--balance B`` gives:
  the conformal map, then Gauss-Newton on the angle and log-area errors together; its seconds
  are the whole map's, and ``x`` is that over the conformal map's.

Columns: seconds (of that row's own work), flipped triangles (the exact orientation test), degree,
angle mean, mean and std of |log area ratio| (Choi's measure), p99, mean relative edge length
error at equal area, the share of the faces given less than half their share of the area, and the
share of the sphere the smallest tenth of the faces holds beside the share the smallest tenth
holds on the surface (the ideal). After each mesh, a ``verdict`` line: whether the curve of the
balances (angle mean against mean |log area|, piecewise linear) passes below the anchor's point,
balance 0.5's area and angle over the conformal map's, and the least angle error of any row
with at most half the conformal map's area error, over the conformal map's. ``--plot PREFIX`` writes
``PREFIX_MESH.png``: angle mean against mean |log area| and against length error, the balances'
curve drawn through, and where it was run, the published SDEM's point (:data:`SDEM_RUN`). Nothing
is asserted.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from accuracy import _lapy  # (this folder is on sys.path when run as a script)
from conformap import sphere_map
from conformap.mesh.distortion import distortion_summary
from conformap.mesh.geometry import face_areas
from conformap.refine import trade_angle_for_area
from speed import load

MESHES = ["spot", "screwdriver", "elephant", "homer", "armadillo", "bunny_closed", "brain_lh_white_fsaverage5"]


#: The spherical density-equalizing map (Lyu, Lui and Choi 2024) as published, run under GNU Octave on
#: these meshes (``../shared/research/tradeoff-anchors.md``): seconds, flipped triangles, angle mean,
#: mean |log area ratio|. Shown beside the rows measured here, not run by this script.
SDEM_RUN = {
    "spot": (7.5, 3, 24.7, 0.118),
    "screwdriver": (197.0, 0, 3.39, 5.346),
    "elephant": (330.0, 88, 18.9, 2.018),
    "homer": (210.0, 0, 7.74, 4.214),
    "brain_lh_white_fsaverage5": (16.0, 0, 16.8, 0.044),
}


def under_half(V, S, F) -> float:
    """The share of the faces whose share of the sphere is under half their share of the surface."""
    a, b = face_areas(V, F), face_areas(S, F)
    return float(np.mean(b / b.sum() < 0.5 * a / a.sum()))


def smallest_tenth(a: np.ndarray) -> float:
    """The share of ``a``'s total that its smallest tenth of entries holds."""
    a = np.sort(a)
    return float(a[: max(1, len(a) // 10)].sum() / a.sum())


def figures(V, S, F, seconds: float) -> dict:
    d = distortion_summary(V, S, F)
    return {
        "seconds": seconds,
        "flipped": d["flipped"],
        "degree": d["degree"],
        "angle_mean": d["angle_mean"],
        "log_area_mean_abs": d["log_area_mean_abs"],
        "log_area_std_abs": d["log_area_std_abs"],
        "log_area_p99_abs": d["log_area_p99_abs"],
        "length_error": d["length_error"],
        "under_half": under_half(V, S, F),
        "smallest_tenth": smallest_tenth(face_areas(S, F)),
        "smallest_tenth_ideal": smallest_tenth(face_areas(V, F)),
    }


def anchor(V, F):
    """LaPy's Choi-Lam-Lui map and its Moebius area correction (``accuracy._lapy``, relaxed to exact
    zeros as the original), or None without LaPy."""
    try:
        import lapy  # noqa: F401
    except ImportError:
        return None
    t0 = time.perf_counter()
    S = _lapy(V, F, True, True)
    return S / np.linalg.norm(S, axis=1, keepdims=True), time.perf_counter() - t0


def rows_for(name: str, weights: list[float], iterations: int, balances: list[float]) -> list[tuple[str, dict]]:
    V, F = load(name)
    t0 = time.perf_counter()
    m = sphere_map(V, F)
    rows = [("conformal", figures(V, m.S, m.F, time.perf_counter() - t0))]
    peer = anchor(V, F)
    if peer is not None:
        rows.append(("cll+moebius", figures(V, peer[0], F, peer[1])))
    for w in weights:
        t0 = time.perf_counter()
        T, _ = trade_angle_for_area(V, m.F, m.S, weights=(1.0, w, 0.0), iterations=iterations)
        rows.append((f"trade w{w:g}", figures(V, T, m.F, time.perf_counter() - t0)))
    for b in balances:
        t0 = time.perf_counter()
        mb = sphere_map(V, F, balance=b)
        rows.append((f"balance {b:g}", figures(V, mb.S, mb.F, time.perf_counter() - t0)))
    return rows


def below(curve: list[dict], point: dict) -> bool:
    """Whether the piecewise-linear curve (angle mean against mean |log area|) passes below ``point``:
    at the point's area error, less angle error (a curve that never gets down to it: no)."""
    xs = np.array([r["log_area_mean_abs"] for r in curve])
    ys = np.array([r["angle_mean"] for r in curve])
    order = np.argsort(xs)
    x, y = point["log_area_mean_abs"], point["angle_mean"]
    if x < xs.min():
        return False
    return bool(np.interp(x, xs[order], ys[order]) < y)


def verdict(rows) -> str:
    r = dict(rows)
    curve = [r["conformal"], *[v for k, v in rows if k.startswith("balance ")]]
    words = []
    if "cll+moebius" in r:
        words.append(f"curve below cll+moebius: {'yes' if below(curve, r['cll+moebius']) else 'NO'}")
    if "balance 0.5" in r:
        a = r["balance 0.5"]["log_area_mean_abs"] / r["conformal"]["log_area_mean_abs"]
        g = r["balance 0.5"]["angle_mean"] / r["conformal"]["angle_mean"]
        words.append(f"balance 0.5 area x{a:.2f} angle x{g:.2f}")
    if "balance 1" in r:
        words.append(f"balance 1 area {r['balance 1']['log_area_mean_abs']:.3f}")
    goal = 0.5 * r["conformal"]["log_area_mean_abs"]
    half = [v["angle_mean"] for k, v in rows if k != "cll+moebius" and v["log_area_mean_abs"] <= goal]
    if half:
        words.append(f"least angle at half the area x{min(half) / r['conformal']['angle_mean']:.2f}")
    slow = max((v["seconds"] / r["conformal"]["seconds"] for k, v in rows if k.startswith("balance ")), default=0)
    return ", ".join([*words, f"slowest balance x{slow:.1f} the conformal map's time"])


def plot(prefix: str, name: str, rows) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, key, label in zip(
        axes, ("log_area_mean_abs", "length_error"), ("mean |log area ratio|", "length error"), strict=True
    ):
        curve = [(r[key], r["angle_mean"]) for method, r in rows if method == "conformal" or "balance" in method]
        ax.plot(*zip(*curve, strict=True), "-", color="0.6", zorder=0)  # (in order of balance)
        for method, r in rows:
            ax.plot(r[key], r["angle_mean"], "s" if method == "cll+moebius" else "o")
            ax.annotate(method, (r[key], r["angle_mean"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        if key == "log_area_mean_abs" and name in SDEM_RUN:
            _, flips, angle, area = SDEM_RUN[name]
            ax.plot(area, angle, "^", color="k")
            ax.annotate(f"sdem (Octave run, {flips} flipped)", (area, angle), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")  # fmt: skip
        ax.set_xlabel(label)
        ax.set_ylabel("angle mean (degrees)")
    fig.suptitle(name)
    fig.tight_layout()
    fig.savefig(f"{prefix}_{name}.png", dpi=110)
    plt.close(fig)


def merged_runs(paths: list[str]) -> dict[str, dict]:
    """The rows of these ``--json`` files by mesh, a later file's row replacing an earlier one's."""
    merged: dict[str, dict] = {}
    for path in paths:
        for mesh, rows in json.loads(Path(path).read_text()).items():
            merged.setdefault(mesh, {}).update(rows)
    return merged


def _order(method: str) -> tuple:
    """Rows in the order conformal, anchor, fixed weights, balances (each by its number)."""
    kind, _, value = method.partition(" ")
    try:
        number = float(value.lstrip("w"))
    except ValueError:
        number = 0.0
    return {"conformal": 0, "cll+moebius": 1, "trade": 2, "balance": 3}.get(kind, 4), number


def table(merged: dict[str, dict]) -> str:
    """The documentation's markdown table of these rows."""
    lines = [
        "| mesh | map | s | x conformal | flipped | angle mean | mean \\|log area\\| | length error "
        "| faces under half |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for mesh, rows in merged.items():
        base = rows["conformal"]["seconds"]
        for method, r in sorted(rows.items(), key=lambda kv: _order(kv[0])):
            lines.append(
                f"| {mesh} | {method} | {r['seconds']:.2f} | {r['seconds'] / base:.1f} | {r['flipped']} | "
                f"{r['angle_mean']:.2f} | {r['log_area_mean_abs']:.3f} | {r['length_error']:.3f} | "
                f"{r['under_half']:.3f} |"
            )
        if mesh in SDEM_RUN:
            sec, flips, angle, area = SDEM_RUN[mesh]
            lines.append(f"| {mesh} | sdem (Octave run) | {sec:.1f} | - | {flips} | {angle:.2f} | {area:.3f} | - | - |")
    return "\n".join(lines)


def front_table(merged: dict[str, dict]) -> str:
    """The markdown table of the meshes run with ``--weights``: the conformal map's figures, balance
    0.5's, and the least angle error of the trade's fixed-weight rows at most at half the area error."""
    lines = [
        "| mesh | conformal angle / area | balance 0.5 | the front's least angle at half the area | x conformal |",
        "|---|---|---|---|---|",
    ]
    for mesh, rows in merged.items():
        front = {k: v for k, v in rows.items() if k.startswith("trade w")}
        if not front or "balance 0.5" not in rows:
            continue
        c, b = rows["conformal"], rows["balance 0.5"]
        half = [v for v in front.values() if v["log_area_mean_abs"] <= 0.5 * c["log_area_mean_abs"]]
        least = min(half, key=lambda v: v["angle_mean"], default=None)
        shown = "none" if least is None else f"{least['angle_mean']:.2f} (area {least['log_area_mean_abs']:.3f})"
        ratio = "-" if least is None else f"{least['angle_mean'] / c['angle_mean']:.1f}"
        lines.append(
            f"| {mesh} | {c['angle_mean']:.2f} / {c['log_area_mean_abs']:.3f} | "
            f"{b['angle_mean']:.2f} / {b['log_area_mean_abs']:.3f} | {shown} | {ratio} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("meshes", nargs="*", default=MESHES)
    ap.add_argument("--weights", default="", help="area weights of the trade's fixed-weight rows, comma-separated")
    ap.add_argument("--iterations", type=int, default=60, help="the fixed-weight rows' steps at most")
    ap.add_argument("--balances", default="0.25,0.5,0.75,1", help="balances, comma-separated")
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--plot", metavar="PREFIX", help="write PREFIX_MESH.png per mesh")
    ap.add_argument("--table", nargs="+", metavar="JSON", help="print the markdown table of these runs and stop")
    args = ap.parse_args()
    if args.table:
        merged = merged_runs(args.table)
        print(table({m: {k: v for k, v in rows.items() if not k.startswith("trade w")} for m, rows in merged.items()}))
        print()
        print(front_table(merged))
        for mesh, rows in merged.items() if args.plot else ():
            plot(args.plot, mesh, list(rows.items()))
        return
    weights = [float(w) for w in args.weights.split(",") if w]
    balances = [float(b) for b in args.balances.split(",") if b]
    head = f"{'mesh':26s} {'method':12s} {'s':>7s} {'flips':>5s} {'degree':>7s} {'angle':>6s} "
    print(head + f"{'log area':>9s} {'std':>6s} {'p99':>6s} {'length':>7s} {'<half':>6s} {'tenth (ideal)':>18s}")
    out = {}
    for name in args.meshes:
        rows = rows_for(name, weights, args.iterations, balances)
        out[name] = dict(rows)
        for method, r in rows:
            print(
                f"{name:26s} {method:12s} {r['seconds']:7.2f} {r['flipped']:5d} {r['degree']:7.4f} "
                f"{r['angle_mean']:6.2f} {r['log_area_mean_abs']:9.3f} {r['log_area_std_abs']:6.3f} "
                f"{r['log_area_p99_abs']:6.2f} {r['length_error']:7.3f} {r['under_half']:6.3f} "
                f"{r['smallest_tenth']:8.1e} ({r['smallest_tenth_ideal']:.3f})",
                flush=True,
            )
        print(f"{name:26s} verdict: {verdict(rows)}", flush=True)
        if args.plot:
            plot(args.plot, name, rows)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
