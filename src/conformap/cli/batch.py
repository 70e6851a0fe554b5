"""Map many surfaces on Dask, locally or on a cluster: one task per surface, a manifest as results arrive.

Inputs are files, folders (searched recursively) and glob patterns; each surface's map is written
below OUTDIR with the inputs' relative layout (NAME.sphere.EXT), and OUTDIR/manifest.csv gets a row
per surface (status ok / failed / skipped, its error, size, seconds and distortion figures). A bad
surface fails alone; --resume skips the surfaces already done.
"""

from __future__ import annotations

import argparse
import sys
import time

from conformap.cli._options import add_map_options, add_surface_options, job_fields
from conformap.io import WRITE_FORMATS
from conformap.io.files import json_text
from conformap.job import FlattenJob, MapJob, TextureJob

#: --help ends with the glosses of the report's figures.
REPORTS_A_MAP = True
HELP = "map many surfaces on Dask (a local cluster or --scheduler), with a manifest"


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="mesh files, folders or glob patterns (quoted)")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output folder (with manifest.csv)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (tcp://host:8786) instead")
    p.add_argument("--format", choices=WRITE_FORMATS, help="the maps' format (default: each input's)")
    p.add_argument("--resume", action="store_true", help="skip the surfaces the manifest has done with these options")
    p.add_argument(
        "--texture",
        metavar="EXT",
        choices=("glb", "obj", "ply"),
        help="also write NAME.texture.EXT as conformap texture does (with --grid, --checker or --image)",
    )
    p.add_argument("--flatten", action="store_true", help="also write NAME.flat.png as conformap flatten does")
    g = p.add_argument_group("texture and flat map options")
    tex = g.add_mutually_exclusive_group()
    tex.add_argument("--image", metavar="IMG", help="texture image for --texture")
    tex.add_argument("--grid", action="store_true", help="latitude/longitude grid for --texture")
    tex.add_argument("--checker", action="store_true", help="checkerboard for --texture")
    g.add_argument("--projection", choices=("latlong", "mollweide", "stereographic"), help="for --flatten")
    add_map_options(p)
    add_surface_options(p)
    p.add_argument("--json", action="store_true", help="print the manifest's rows as JSON")
    g = p.add_mutually_exclusive_group()
    g.add_argument("-v", "--verbose", action="store_true", help="a line per surface on stderr (default on a terminal)")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


class _Bar:
    """Progress on stderr: a line per surface (verbose) or one line redrawn (a terminal)."""

    def __init__(self, args: argparse.Namespace):
        self.tty = sys.stderr.isatty()
        self.on = not args.quiet and (args.verbose or self.tty)
        self.verbose = args.verbose
        self.t0 = time.perf_counter()
        self.counts = {"ok": 0, "failed": 0, "skipped": 0}

    def __call__(self, row: dict, done: int, total: int) -> None:
        self.counts[row["status"]] = self.counts.get(row["status"], 0) + 1
        if not self.on:
            return
        rate = done / max(time.perf_counter() - self.t0, 1e-9)
        head = f"[{done:{len(str(total))}d}/{total}] {rate:.2f} surfaces/s; " + ", ".join(
            f"{k} {v}" for k, v in self.counts.items()
        )
        if self.verbose or not self.tty:
            print(f"{head}: {row['status']} {row['input']}", file=sys.stderr, flush=True)
        else:
            print(f"\r{head}", end="\n" if done == total else "", file=sys.stderr, flush=True)


#: How long ``--scheduler`` waits for the scheduler to answer.
SCHEDULER_TIMEOUT = "10s"


def run(args: argparse.Namespace) -> int:
    from conformap._exceptions import OptionError
    from conformap._ranges import in_range
    from conformap.batch import map_many

    if args.workers is not None:
        from conformap.batch import max_workers

        most, why = max_workers()
        in_range(f"--workers ({why})", args.workers, 1, most, integer=True)
    if args.scheduler and args.workers:
        raise OptionError("give --workers (a local cluster) or --scheduler (an existing one), not both")
    if (args.image or args.grid or args.checker) and not args.texture:
        raise OptionError("--image, --grid and --checker go with --texture")
    if args.projection and not args.flatten:
        raise OptionError("--projection goes with --flatten")
    client = None
    if args.scheduler:
        from conformap.batch import needs_dask

        try:
            client = needs_dask().Client(args.scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, ValueError, TypeError) as exc:  # (no scheduler there, or no address at all)
            raise OptionError(
                f"--scheduler {args.scheduler}: no Dask scheduler to connect to in {SCHEDULER_TIMEOUT} "
                f"({type(exc).__name__}: {exc})"
            ) from None
    quiet_dask()
    bar = _Bar(args)
    t0 = time.perf_counter()
    try:
        rows = map_many(
            args.inputs,
            args.output,
            client=client,
            workers=args.workers,
            job=job_fields(MapJob, args),
            texture=(f".{args.texture}", job_fields(TextureJob, args)) if args.texture else None,
            flatten=job_fields(FlattenJob, args) if args.flatten else None,
            fmt=args.format,
            resume=args.resume,
            progress=bar,
        )
    finally:
        if client is not None:
            client.close()
    seconds = time.perf_counter() - t0
    if args.json:
        print(json_text(rows))
    else:
        print_summary(rows, seconds, args.output)
    return 0 if all(r["status"] != "failed" for r in rows) else 1


def quiet_dask() -> None:
    """Turn Dask's terminal lines below error level off for the rest of the command's process: its
    cluster silences them only while it is open, and a stream closing after a Ctrl-C printed an
    INFO line below the batch's one line."""
    import logging

    from conformap.batch import needs_dask

    needs_dask()  # (distributed's handlers are made as it is imported)
    for handler in logging.getLogger("distributed").handlers:
        if isinstance(handler, logging.StreamHandler):
            handler.setLevel(logging.ERROR)


def print_summary(rows: list[dict], seconds: float, outdir: str) -> None:
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "skipped")}
    done = [r for r in rows if r["status"] == "ok" and r["seconds"] != ""]
    slowest = sorted(done, key=lambda r: -float(r["seconds"]))[:3]
    lines = [
        f"batch:             {len(rows)} surfaces: {counts['ok']} ok, {counts['failed']} failed, "
        f"{counts['skipped']} skipped (done before) in {seconds:.1f} s ({len(rows) / max(seconds, 1e-9):.2f} per s)",
        *(f"slowest:           {r['input']} ({float(r['seconds']):.1f} s)" for r in slowest),
        *(f"failed:            {r['input']}: {r['error']}" for r in rows if r["status"] == "failed"),
        f"manifest:          {outdir}/manifest.csv",
    ]
    print("\n".join(lines))
