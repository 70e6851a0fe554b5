"""Batch throughput: surfaces per second with 1 and 2 Dask workers, and the batch's overhead.

Run: python benchmarks/batch.py [--quality fast|balanced|best] [--copies K]

The surfaces: the small shared meshes (where ../shared is there) and generated bumpy spheres, K
copies of each set. Printed side by side: mapping them one after another in this process, as
``conformap map`` does (read, map, write; the baseline), and ``conformap.batch.map_many`` on a
local cluster of 1 and of 2 worker processes, each time from a fresh cluster (its start counted)
and once more on the same cluster (warm: numba's compiled code loaded, modules imported). The
overhead is the 1-worker batch's time over the baseline's. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import shutil
import tempfile
import time
from pathlib import Path

from conformap import gallery, write_mesh
from conformap.batch import local_cluster, map_many
from conformap.cli import main

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"
SMALL = ["spot", "bunny_closed", "decimated_knight", "screwdriver", "cheburashka", "homer", "elephant", "fandisk"]


def make_inputs(folder: Path, copies: int) -> list[Path]:
    paths = []
    for k in range(copies):
        for name in SMALL:
            if (SHARED / f"{name}.obj").exists():
                p = folder / f"{name}_{k}.obj"
                shutil.copy(SHARED / f"{name}.obj", p)
                paths.append(p)
        for j in range(4):
            p = folder / f"bumpy_{k}_{j}.obj"
            write_mesh(p, *gallery.bumpy_sphere(4, amplitude=0.15 + 0.05 * j))
            paths.append(p)
    return paths


def sequential(paths: list[Path], out: Path, args: list[str]) -> float:
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    for p in paths:
        with contextlib.redirect_stdout(io.StringIO()):
            main(["map", str(p), "-o", str(out / f"{p.stem}.sphere.obj"), *args, "-q"])
    return time.perf_counter() - t0


def batched(paths: list[Path], out: Path, args: list[str], workers: int) -> tuple[float, float]:
    from distributed import Client

    t0 = time.perf_counter()
    with local_cluster(workers) as cluster, Client(cluster) as client:
        job = {"options": {"quality": args[args.index("--quality") + 1]}}
        rows = map_many(paths, out / "cold", client=client, job=job)
        cold = time.perf_counter() - t0
        t1 = time.perf_counter()
        map_many(paths, out / "warm", client=client, job=job)
        warm = time.perf_counter() - t1
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        raise SystemExit(f"{len(failed)} surfaces failed: {failed[0]['error']}")
    return cold, warm


def main_() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quality", default="fast", choices=("fast", "balanced", "best"))
    ap.add_argument("--copies", type=int, default=1)
    a = ap.parse_args()
    args = ["--quality", a.quality]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "in"
        folder.mkdir()
        paths = make_inputs(folder, a.copies)
        n = len(paths)
        print(
            f"{n} surfaces ({'shared and ' if (SHARED / 'spot.obj').exists() else ''}generated), --quality {a.quality}"
        )
        base = sequential(paths, Path(tmp) / "seq", args)
        print(f"  one after another in one process   {base:7.1f} s  {n / base:5.2f} surfaces/s")
        for w in (1, 2):
            cold, warm = batched(paths, Path(tmp) / f"w{w}", args, w)
            label = f"batch, {w} worker{'s' if w > 1 else ' '} (cluster start)"
            print(
                f"  {label}  {cold:7.1f} s  {n / cold:5.2f} surfaces/s   warm {warm:6.1f} s  {n / warm:5.2f} surfaces/s"
            )
            if w == 1:
                print(f"  overhead of the batch (1 worker): {100 * (cold / base - 1):+.0f}% with the cluster's start, "
                      f"{100 * (warm / base - 1):+.0f}% warm")  # fmt: skip


if __name__ == "__main__":
    main_()
