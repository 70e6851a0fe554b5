"""Seconds, peak memory and accuracy of every quality preset, the paper's method and the peer, by mesh size.

Run: python benchmarks/speed.py [MESH ...] [--methods fast,balanced,...] [--max-vertices N]
     [--best-max N] [--rounds N] [--plot speed.png]

MESH is a file, a name in ../shared/meshes (``spot``) or a generated surface ``bumpy:K`` /
``icosphere:K`` (10 * 4^K + 2 vertices: K = 5, 6, 7, 8, 9 give 10k, 41k, 164k, 655k, 2.6M) or
``subdivided:NAME:K``, a shared mesh split 1-to-4 K times (``subdivided:bumpy_cube:3``: 1.28M
vertices; ``subdivided:brain_rh_white_pycortex_S1:1``: 606k).
Default: the generated bumpy spheres from 10k to 655k vertices and the 16 shared meshes.

Methods (``--methods``, default all but ``cli``):

* ``fast``, ``balanced`` (the default), ``best``: ``conformap.sphere_map(V, F, quality=...)``;
* ``paper``: ``method="paper"``, the paper's map alone;
* ``north``: ``balanced`` with a north pole (the highest vertex), as ``conformap map --north V``
  maps, so the poles' cost shows; ``texture``: the same and the texture coordinates, as
  ``conformap texture`` (without writing);
* ``peer``: LaPy 1.7's ``spherical_conformal_map`` (Choi-Lam-Lui) with its zero-area check
  relaxed to exact zeros, as the original behaves (``pip install lapy``);
* ``fast:superlu``, ``fast:amg``, ``balanced:superlu``, ... : a preset without CHOLMOD
  (``CONFORMAP_CHOLMOD=0``, as for users without cvxopt), with SuperLU (``solver="direct"``) or
  pyamg's multigrid (``solver="amg"``), to compare the two (what ``solver="auto"`` chooses between);
* ``cli``: the whole ``conformap map MESH -o OUT.obj`` process (start, read, check, map, write);
  ``cli-freesurfer``: the same from a FreeSurfer surface to its sphere (``map rh.white -o rh.sphere``),
  ``cli-freesurfer-fast`` with ``--quality fast``;
* any of the others with ``-warm`` (``fast-warm``, ``peer-warm``): its second call in the process,
  timed after an untimed first, as a program mapping many surfaces sees it (the first call of a
  process also loads the lazily imported modules, and numba's compiled code where the kernels could not be
  built ahead of time: 0.4-0.8 s on 2 cores; the built ones load in a millisecond).

``--rounds N`` runs the methods of a mesh N times in turn (each round every method once, so that a
round's runs share the machine's pace) and then prints, per method, the median seconds and the
median and range of its seconds over the peer's of the same round: this machine's pace drifts by
20-40% within minutes (LaPy's brain map 4.4-6.8 s in one hour), more than the speed issue's bounds
leave, so one run against another says little.

Each run is a fresh process (``--worker``), so its peak resident memory is its own. The
table gives seconds (the map call alone, validation included; the whole process for ``cli``),
peak MB, degree, flipped triangles, mean and max corner-angle error (degrees) and, per method,
the growth exponent of seconds against vertices fitted over the generated meshes of at least
100k vertices. ``--plot`` writes time against vertices as a PNG (matplotlib). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"
GENERATED = ["bumpy:5", "bumpy:6", "bumpy:7", "bumpy:8"]
METHODS = ["paper", "fast", "balanced", "best", "north", "texture", "peer"]
#: A method's suffix for its second call in one process (``fast-warm``, ``peer-warm``).
WARM = "-warm"
#: ``best`` above this many vertices takes minutes; skipped unless --best-max says otherwise.
BEST_MAX = 200_000


def load(spec: str):
    import conformap

    if ":" in spec and not Path(spec).exists():
        kind, *args = spec.split(":")
        if kind == "subdivided":  # subdivided:NAME:K, a shared mesh split 1-to-4 K times
            return conformap.gallery.subdivide(*load(args[0]), times=int(args[1]))
        return {"icosphere": conformap.gallery.icosphere, "bumpy": conformap.gallery.bumpy_sphere}[kind](int(args[0]))
    shared = Path(os.environ.get("CONFORMAP_SHARED_MESHES", SHARED))
    path = Path(spec) if Path(spec).exists() else shared / f"{spec}.obj"
    mf = conformap.read_mesh(path)
    return mf.V, mf.F


def _peer(V, F):
    import lapy
    import lapy.conformal as lc

    def exact_zero_only(values, name):
        if np.any(np.asarray(values) == 0):
            raise ValueError(f"{name} contains exact zeros")

    lc._ensure_nonzero_array = exact_zero_only
    return lc.spherical_conformal_map(lapy.TriaMesh(V, F))


def _map(V, F, method: str) -> tuple[np.ndarray, dict]:
    """One map by ``method`` (not a ``cli`` one): the points and the stages' seconds."""
    import conformap

    if method == "peer":
        return _peer(V, F), {}
    method, _, solver = method.partition(":")
    poles = method in ("north", "texture")
    kw = {"method": "paper"} if method == "paper" else {"quality": "balanced" if poles else method}
    if solver:
        kw["solver"] = {"superlu": "direct", "amg": "amg"}[solver]
    if poles:
        kw["north"] = int(np.argmax(V[:, 2]))
    m = conformap.sphere_map(V, F, **kw)
    if method == "texture":
        from conformap.texture import texture_coordinates

        texture_coordinates(V, F, m.S)
    stages = {k: v for k, v in m.timings.items() if k != "total"}
    stages.update({f"step:{s.name}": s.seconds for s in m.steps})
    return m.S, stages


def worker(spec: str, method: str) -> dict:
    """One run in this process: the figures as a dict."""
    import conformap
    import conformap.maps.sphere  # noqa: F401  (the package loads its modules when first used: not in the timed call)
    from conformap.mesh.distortion import distortion_summary

    if method.startswith("peer"):
        import lapy.conformal  # noqa: F401  (likewise)
    V, F = load(spec)
    out: dict = {"vertices": len(V)}
    if method in ("cli", "cli-freesurfer", "cli-freesurfer-fast"):
        with tempfile.TemporaryDirectory() as tmp:
            if method == "cli":
                path, result = Path(tmp) / "in.obj", Path(tmp) / "out.obj"
                conformap.write_mesh(path, V, F)
            else:  # (a FreeSurfer surface in, its ?h.sphere out, as a neuroimaging user runs it)
                path, result = Path(tmp) / "rh.white", Path(tmp) / "rh.sphere"
                conformap.write_mesh(path, V, F, format="freesurfer")
            t = time.perf_counter()
            fast = ["--quality", "fast"] if method.endswith("-fast") else []
            subprocess.run(
                [sys.executable, "-m", "conformap", "map", str(path), "-o", str(result), *fast],
                check=True, capture_output=True,
            )  # fmt: skip
            out["seconds"] = time.perf_counter() - t
            S = conformap.read_mesh(result).V
            S = S / np.linalg.norm(S, axis=1, keepdims=True)  # (the FreeSurfer sphere has radius 100)
            out["peak_mb"] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    else:
        warm = method.endswith(WARM)
        if warm:  # (a second call in the process: the kernels and the imports loaded by the first)
            method = method.removesuffix(WARM)
            _map(V, F, method)
        t = time.perf_counter()
        S, stages = _map(V, F, method)
        out["seconds"] = time.perf_counter() - t
        out["stages"] = stages
        out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    d = distortion_summary(V, S, F)
    out.update({k: float(d[k]) for k in ("degree", "flipped", "angle_mean", "angle_max")})
    return out


def run(spec: str, method: str, timeout: float) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS=os.environ.get("OMP_NUM_THREADS", "2"))
    if ":" in method:  # (a preset as users without cvxopt run it)
        env["CONFORMAP_CHOLMOD"] = "0"
    try:
        p = subprocess.run(
            [sys.executable, __file__, "--worker", spec, method],
            capture_output=True, text=True, timeout=timeout, env=env,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return {"error": f"over {timeout:.0f} s"}
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["?"])[-1]
        return {"error": last[:60]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def _mesh_rows(spec: str, methods: list[str], args) -> list[dict]:
    """The runs of one mesh: ``args.rounds`` rounds of the methods in turn, each printed as it ends."""
    rows: list[dict] = []
    size = 0  # vertices, once a run of this mesh has said
    for turn in range(args.rounds):
        for method in methods:
            if method.removesuffix(WARM) == "best" and size > args.best_max:
                continue
            r = run(spec, method, args.timeout)
            r.update(mesh=spec, method=method, round=turn)
            rows.append(r)
            if "error" in r:
                print(f"{spec:28s} {method:16s} {r['error']}", flush=True)
                continue
            size = r["vertices"]
            if args.max_vertices and r["vertices"] > args.max_vertices:
                return rows
            print(
                f"{spec:28s} {method:16s} {r['vertices']:8d} {r['seconds']:8.2f} {r['peak_mb']:8.0f} "
                f"{r['degree']:6.2f} {int(r['flipped']):5d} {r['angle_mean']:7.3f} {r['angle_max']:7.2f}",
                flush=True,
            )
    if args.rounds > 1:
        _print_rounds([r for r in rows if "error" not in r], methods)
    return rows


def _print_rounds(rows: list[dict], methods: list[str]) -> None:
    """Per method of one mesh's rounds: the median seconds and, where the peer ran, the median and
    range of the method's seconds over the peer's of the same round (a ``-warm`` method's over
    ``peer-warm``'s where that ran: second calls against second calls)."""
    peers = {p: {r["round"]: r["seconds"] for r in rows if r["method"] == p} for p in ("peer", "peer" + WARM)}
    for method in methods:
        own = [r for r in rows if r["method"] == method]
        if not own:
            continue
        line = f"  {rows[0]['mesh']:26s} {method:16s} median {np.median([r['seconds'] for r in own]):7.2f} s"
        ref = "peer" + WARM if method.endswith(WARM) and peers["peer" + WARM] else "peer"
        ratios = [r["seconds"] / peers[ref][r["round"]] for r in own if r["round"] in peers[ref]]
        if ratios and not method.startswith("peer"):
            line += f", x {ref} median {np.median(ratios):.2f} (rounds {min(ratios):.2f}-{max(ratios):.2f})"
        print(line + f" over {len(own)} rounds", flush=True)


def growth(rows: list[tuple[int, float]]) -> float:
    """Least-squares slope of log seconds against log vertices."""
    n, t = np.log([r[0] for r in rows]), np.log([r[1] for r in rows])
    return float(np.polyfit(n, t, 1)[0]) if len(rows) >= 2 else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--best-max", type=int, default=BEST_MAX, help="skip best above this many vertices")
    ap.add_argument("--max-vertices", type=int, default=None, help="skip meshes above this many vertices")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per run")
    ap.add_argument("--rounds", type=int, default=1, help="run the methods of each mesh this many times in turn")
    ap.add_argument("--plot", default=None, help="write seconds against vertices as this PNG")
    ap.add_argument("--json", default=None, help="also write every row to this JSON file")
    ap.add_argument("--shared", default=None, help=f"folder of the shared meshes (default {SHARED})")
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.shared:
        os.environ["CONFORMAP_SHARED_MESHES"] = args.shared  # (the workers read it)
    shared = Path(os.environ.get("CONFORMAP_SHARED_MESHES", SHARED))
    if args.worker:
        print(json.dumps(worker(*args.worker)))
        return
    specs = args.meshes or GENERATED + ([p.stem for p in sorted(shared.glob("*.obj"))] if shared.is_dir() else [])
    methods = args.methods.split(",")
    if any(m.startswith("cli") and m.endswith(WARM) for m in methods):
        ap.error(f"the cli methods are whole processes: no {WARM} form")
    print(f"{'mesh':28s} {'method':16s} {'vertices':>8s} {'seconds':>8s} {'peak MB':>8s} {'degree':>6s} "
          f"{'flips':>5s} {'mean':>7s} {'max':>7s}", flush=True)  # fmt: skip
    rows = []
    for spec in specs:
        rows += _mesh_rows(spec, methods, args)
    print("\ngrowth exponent (generated meshes of >= 100k vertices):")
    for method in methods:
        pts = [(r["vertices"], r["seconds"]) for r in rows if r["method"] == method and "error" not in r
               and ":" in r["mesh"] and r["vertices"] >= 100_000 and r["round"] == 0]  # fmt: skip
        print(f"  {method:16s} {growth(pts):5.2f}  ({len(pts)} sizes)")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 5), dpi=120)
        for method in methods:
            pts = sorted((r["vertices"], r["seconds"]) for r in rows
                         if r["method"] == method and "error" not in r and r["round"] == 0)  # fmt: skip
            if pts:
                ax.loglog(*zip(*pts, strict=True), "o-", label=method)
        ax.set_xlabel("vertices")
        ax.set_ylabel("seconds (map call; whole process for cli)")
        ax.set_title("conformap: seconds against mesh size")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot)
        print(f"wrote: {args.plot}")


if __name__ == "__main__":
    main()
