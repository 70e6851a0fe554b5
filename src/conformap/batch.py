"""Map many surfaces on Dask: one task per surface, a manifest written as results arrive, resumable.

:func:`map_many` maps every input in its own task on a Dask ``distributed`` cluster: a local one
of ``workers`` processes (one thread each) by default, or the ``client`` given (an existing
scheduler, a SLURM or PBS cluster through dask-jobqueue). Each task runs exactly what
``conformap map`` runs on the surface alone (:func:`conformap.job.run_map`, and the texture or flatten
job when asked), so a
surface's output is the same in a batch as on its own; a bad surface fails alone, with its error
in the manifest. Each result is appended to ``OUTDIR/manifest.csv`` as it arrives (and the
manifest rewritten whole, atomically, at the end, with ``manifest.json`` beside it), so a crash
loses nothing already done;
``resume=True`` skips the inputs whose row says ``ok`` for the same options and whose outputs
exist. A worker that dies has its tasks run again elsewhere (Dask's scheduler does that).

Dask is the ``batch`` extra (``pip install 'conformap[batch]'``).
"""

from __future__ import annotations

import csv
import glob
import json
import logging
import os
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from conformap._exceptions import ConformapError, OptionError
from conformap._optional import require
from conformap._ranges import in_range
from conformap.io import FORMATS, mesh_suffix
from conformap.io.files import json_text

__all__ = [
    "BatchInput",
    "find_inputs",
    "map_many",
    "map_one",
    "local_cluster",
    "MANIFEST_FIELDS",
    "read_manifest",
    "output_name",
    "options_text",
    "needs_dask",
]

#: The manifest's columns, in order.
MANIFEST_FIELDS = (
    "input",
    "output",
    "status",
    "error",
    "vertices",
    "faces",
    "seconds",
    "target",
    "degree",
    "flipped",
    "angle_mean",
    "angle_max",
    "log_area_mean_abs",
    "length_error",
    "worker",
    "conformap_version",
    "options",
)
#: glibc's ``MALLOC_TRIM_THRESHOLD_`` for local workers: Dask's 64 KiB hands every large temporary
#: back to the system, and the page faults of getting it again slow a worker's maps noticeably.
MALLOC_TRIM = 2**30
#: The suffix each forced ``--format`` writes.
FORMAT_SUFFIX = {**{fmt: s for s, fmt in FORMATS.items()}, "gifti": ".gii", "freesurfer": ""}


@dataclass(frozen=True)
class BatchInput:
    """One surface of a batch: where it is and where, under the output folder, its map goes."""

    path: Path
    relative: Path


def _mesh_suffix(name: str) -> str:
    """The suffix of a mesh a batch maps (glTF is not one: a map cannot be written as glTF)."""
    return mesh_suffix(name, gltf=False)


def _is_surface(p: Path) -> bool:
    from conformap.io.neuro import is_freesurfer

    if _mesh_suffix(p.name):
        return True
    try:
        return is_freesurfer(p)
    except OSError:
        return False


def find_inputs(items: Iterable[str | os.PathLike], exclude: str | os.PathLike | None = None) -> list[BatchInput]:
    """The surfaces of files, folders (searched recursively) and glob patterns, in a stable order.

    A folder gives its mesh files (OBJ, PLY, OFF, STL, GIFTI, and FreeSurfer surfaces found by
    content) with their paths relative to it; a file or a glob's match gives its name (a glob's,
    relative to the pattern's fixed part). A file named directly is taken whatever it holds (a
    bad one fails in the manifest). Folders and globs leave out what lies in ``exclude`` (the
    batch's output folder, where a rerun would find the maps written before).

    Raises
    ------
    OptionError
        For an input that does not exist or matches nothing, or two inputs with one output path.
    """
    out: list[BatchInput] = []
    for item in items:
        text = str(item)
        p = Path(text)
        if glob.has_magic(text):
            matches = sorted(glob.glob(text, recursive=True))
            if not matches:
                raise OptionError(f"{text}: matches no file")
            root = Path(text.split("*")[0].split("?")[0].split("[")[0])
            root = root if root.is_dir() and text.split("*")[0].endswith(os.sep) else root.parent
            out += [BatchInput(Path(m), Path(m).relative_to(root)) for m in matches if Path(m).is_file()]
        elif p.is_dir():
            found = sorted(q for q in p.rglob("*") if q.is_file() and not q.name.startswith(".") and _is_surface(q))
            out += [BatchInput(q, q.relative_to(p)) for q in found]
        elif p.is_file():
            out.append(BatchInput(p, Path(p.name)))
        else:
            raise OptionError(f"{text}: no such file or folder")
    if exclude is not None:
        skip = Path(exclude).resolve()
        named = {Path(str(item)).resolve() for item in items}
        out = [b for b in out if b.path.resolve() in named or skip not in b.path.resolve().parents]
    seen: dict[Path, Path] = {}
    for b in out:
        if b.relative in seen and seen[b.relative] != b.path:
            raise OptionError(
                f"{b.path} and {seen[b.relative]} would both be written as {b.relative}; "
                "give their folders instead, so the layout below them keeps them apart"
            )
        seen[b.relative] = b.path
    return out


def output_name(
    relative: Path, fmt: str | None = None, what: str = "sphere", suffix: str | None = None, keep_suffix: bool = False
) -> Path:
    """Where a surface's output goes under the output folder: ``name.sphere.ext`` (``lh.white.sphere``
    for a FreeSurfer surface), in the input's format or ``fmt``'s, or with ``suffix``; with
    ``keep_suffix`` the input's suffix stays in the name (``name.off.sphere.obj``: see :func:`shared_names`)."""
    own = _mesh_suffix(relative.name)
    base = relative.name if keep_suffix else relative.name[: len(relative.name) - len(own)]
    if suffix is None:
        suffix = FORMAT_SUFFIX[fmt] if fmt is not None else (".gii" if own.lower() == ".gii.gz" else own)
    return relative.with_name(f"{base}.{what}{suffix}")


def _without_suffix(relative: Path) -> Path:
    return relative.with_name(relative.name[: len(relative.name) - len(_mesh_suffix(relative.name))])


def shared_names(found: list[BatchInput]) -> set[Path]:
    """The inputs whose names without their suffixes are another input's too (``ico.off`` and
    ``ico.stl``): their outputs keep the suffix in their names, so that every input has its own."""
    count = Counter(_without_suffix(b.relative) for b in found)
    return {b.relative for b in found if count[_without_suffix(b.relative)] > 1}


def map_one(path: str, output: str, job: Mapping[str, Any] | None = None, extra: Sequence[tuple] = ()):
    """Map one surface as :func:`conformap.job.run_map` does (then the texture or flatten jobs of ``extra``):
    a manifest row.

    Runs in a Dask worker (or anywhere, several at once); never raises for a bad surface: its error
    goes in the row.

    Parameters
    ----------
    path, output : str
    job : mapping, optional
        The :class:`~conformap.job.MapJob` fields but ``input`` and ``output``, e.g.
        ``{"options": {"quality": "fast"}, "fill_holes": -1}``.
    extra : list of (kind, output, fields)
        Further jobs on the same input, ``kind`` ``"texture"`` or ``"flatten"`` with the fields of its
        :class:`~conformap.job.TextureJob` or :class:`~conformap.job.FlattenJob`, e.g.
        ``("texture", "a.glb", {"grid": True})``.

    Returns
    -------
    dict
        The row's fields (:data:`MANIFEST_FIELDS`).
    """
    from conformap.job import FlattenJob, MapJob, TextureJob, run_flatten, run_map, run_texture

    t0 = time.perf_counter()
    job = dict(job or {})
    row = _row(path, output, job, worker=_worker_name())
    Path(output).parent.mkdir(parents=True, exist_ok=True)
    outputs = [output]
    try:
        rep = run_map(MapJob(input=path, output=output, **job))[0]  # (--component all: the largest piece's)
        d = rep["distortion"]
        row.update(
            vertices=rep["vertices"],
            faces=rep["faces"],
            target=rep.get("target", "sphere"),
            degree=d["degree"],
            flipped=d["flipped"],
            angle_mean=d["angle_mean"],
            angle_max=d["angle_max"],
            log_area_mean_abs=d["log_area_mean_abs"],
            length_error=d["length_error"],
        )
        for kind, out, fields in extra:
            if kind == "texture":
                run_texture(TextureJob(input=path, output=out, **fields))
            else:
                run_flatten(FlattenJob(input=path, output=out, **fields))
            outputs.append(out)
    except ConformapError as exc:
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}", seconds=time.perf_counter() - t0)
        return row
    row.update(status="ok", output=";".join(outputs), seconds=time.perf_counter() - t0)
    return row


def options_text(job: Mapping[str, Any]) -> str:
    """A job's fields as the manifest's ``options`` column: compact JSON, keys sorted."""
    return json.dumps(job, sort_keys=True, separators=(",", ":"), default=list)


def _row(path: str, output: str, job: Mapping[str, Any], **fields: Any) -> dict[str, Any]:
    """A manifest row for a surface, its figures empty until the map fills them."""
    from conformap import __version__

    row: dict[str, Any] = dict.fromkeys(MANIFEST_FIELDS, "")
    row.update(input=path, output=output, conformap_version=__version__, options=options_text(job), **fields)
    return row


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"local pid {os.getpid()}"


def read_manifest(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a manifest (a row cut short by a crash is left out); ``[]`` if there is none.

    Raises
    ------
    OptionError
        For a file that is not a manifest (not text, or without the manifest's columns).
    """
    p = Path(path)
    if not p.exists() or p.stat().st_size == 0:
        return []
    try:
        with open(p, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            columns = reader.fieldnames or []
    except (UnicodeDecodeError, csv.Error) as exc:
        raise OptionError(f"{p} is not a batch manifest ({exc}): move it away to start afresh") from None
    if not {"input", "status", "options", "output"} <= set(columns):
        raise OptionError(f"{p} is not a batch manifest (its columns: {columns[:6]}): move it away to start afresh")
    return [r for r in rows if r.get("status") in ("ok", "failed", "skipped") and r.get("options") is not None]


def needs_dask():
    """Dask's distributed scheduler, or MissingDependencyError naming the batch extra."""
    return require("distributed", extra="batch", feature="batch mapping (Dask)")


class _Manifest:
    """The manifest, one row appended (and flushed to disk) per result; rewritten whole at the end."""

    def __init__(self, path: Path, keep: list[dict]):
        self.path = path
        self.rows: dict[str, dict] = {r["input"]: r for r in keep}
        new = not path.exists() or path.stat().st_size == 0
        self.f = open(path, "a", newline="")  # noqa: SIM115 (held open across results)
        self.writer = csv.DictWriter(self.f, fieldnames=MANIFEST_FIELDS, extrasaction="ignore")
        if new:
            try:
                self.writer.writeheader()
                self.f.flush()
            except OSError:  # (a full disk: no empty manifest is left)
                self.f.close()
                path.unlink(missing_ok=True)
                raise

    def add(self, row: dict) -> None:
        self.rows[row["input"]] = row
        self.writer.writerow(row)
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self, order: list[str]) -> list[dict]:
        """Rewrite the manifest with one row per input, in input order (atomically); the rows."""
        from conformap.io.files import atomic_write, write_bytes

        self.f.close()
        rows = [self.rows[i] for i in order if i in self.rows]

        def write(tmp: str) -> None:
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=MANIFEST_FIELDS, extrasaction="ignore")
                w.writeheader()
                w.writerows(rows)

        atomic_write(self.path, write, what="manifest")
        write_bytes(self.path.with_suffix(".json"), json_text(rows).encode(), what="manifest")
        return rows


#: The memory each local worker is counted to need: a 150k-vertex brain's map peaks near 1 GiB.
WORKER_GIB = 1.0


def max_workers() -> tuple[int, str]:
    """The most local workers this machine runs, and why: one a core, and :data:`WORKER_GIB` each of memory."""
    cores = os.cpu_count() or 1
    try:
        gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):  # (no sysconf: the cores alone)
        return cores, f"this machine's {cores} cores"
    most = max(1, min(cores, int(gib // WORKER_GIB)))
    return most, f"this machine's {cores} cores and {gib:.0f} GiB, {WORKER_GIB:g} GiB a worker"


def local_cluster(workers: int | None = None):
    """A Dask cluster on this machine: ``workers`` processes (default the CPU count) of one thread each,
    listening on the loopback interface only (``distributed.LocalCluster``; close it when done).

    Dask's workers start with ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS``
    set to 1 (``distributed.nanny.pre-spawn-environ``): every surface is computed with the same
    single-threaded BLAS, so its map does not depend on the worker it ran on. Dask also sets
    glibc's ``MALLOC_TRIM_THRESHOLD_`` to 64 KiB, which hands every large temporary array back to the
    system and costs the map's numpy work page faults: these workers get :data:`MALLOC_TRIM`.
    """
    most, why = max_workers()
    if workers is not None:
        in_range(f"workers ({why})", workers, 1, most, integer=True)
    distributed = needs_dask()
    import dask

    # (the nannies take their environment from this setting when they start their workers)
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": MALLOC_TRIM}):
        return distributed.LocalCluster(
            n_workers=workers or most,
            silence_logs=logging.ERROR,  # (a cancelled task's warning is no news to a user who stopped it)
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",
            worker_dashboard_address="127.0.0.1:0",
            host="127.0.0.1",
        )


def _plan(found, out: Path, fmt, job: dict, texture, flatten, previous: dict) -> tuple[list, list]:
    """The tasks of a batch, ``(input, output, job, extra)`` each, and the manifest rows of the
    inputs a resumed batch skips (done before with the same options, every output still there)."""
    options = options_text(job)
    jobs, skipped = [], []
    shared = shared_names(found)
    for b in found:
        keep = b.relative in shared
        target = out / output_name(b.relative, fmt, keep_suffix=keep)
        extra = []
        if texture is not None:
            name = output_name(b.relative, None, "texture", texture[0], keep_suffix=keep)
            extra.append(("texture", str(out / name), dict(texture[1])))
        if flatten is not None:
            name = output_name(b.relative, None, "flat", ".png", keep_suffix=keep)
            extra.append(("flatten", str(out / name), dict(flatten)))
        old = previous.get(str(b.path))
        done = old is not None and old["status"] == "ok" and old["options"] == options
        if done and all(Path(p).exists() for p in old["output"].split(";")):
            skipped.append(dict(old, status="skipped"))
        else:
            jobs.append((str(b.path), str(target), job, extra))
    return jobs, skipped


def map_many(
    inputs: Iterable[str | os.PathLike],
    outdir: str | os.PathLike,
    *,
    client: Any = None,
    workers: int | None = None,
    job: Mapping[str, Any] | None = None,
    texture: tuple[str, Mapping[str, Any]] | None = None,
    flatten: Mapping[str, Any] | None = None,
    fmt: str | None = None,
    resume: bool = False,
    progress: Callable[[dict, int, int], None] | None = None,
) -> list[dict]:
    """Map every surface of ``inputs`` (files, folders, globs) under ``outdir``, one Dask task each.

    Parameters
    ----------
    inputs : iterable of paths or glob patterns
    outdir : path
        Maps go to the inputs' relative layout below it (:func:`output_name`), with ``manifest.csv``.
    client : distributed.Client, optional
        Where to run (default: a local cluster of ``workers`` processes, closed at the end).
    workers : int, optional
        The local cluster's processes (default: the CPU count).
    job : mapping, optional
        The :class:`~conformap.job.MapJob` fields for every surface but ``input`` and ``output``:
        ``{"options": {"quality": "fast"}}`` (the :class:`~conformap.MapOptions` fields), surface
        options such as ``"fill_holes": -1``.
    texture : (suffix, fields), optional
        Also write ``name.texture.SUFFIX`` as :func:`conformap.job.run_texture` does with these
        :class:`~conformap.job.TextureJob` fields.
    flatten : mapping, optional
        Also write ``name.flat.png`` as :func:`conformap.job.run_flatten` does with these
        :class:`~conformap.job.FlattenJob` fields.
    fmt : str, optional
        The maps' format (``obj``, ``gifti``, ``freesurfer``, ...; default the input's).
    resume : bool
        Skip inputs whose manifest row is ``ok`` for the same options and whose outputs exist.
    progress : callable, optional
        ``progress(row, done, total)`` after each result (an exception it raises stops the batch,
        the rows so far kept).

    Returns
    -------
    list of dict
        One manifest row per input, in input order.

    Raises
    ------
    MissingDependencyError
        Without Dask (``pip install 'conformap[batch]'``).
    OptionError
        For inputs that do not exist or collide.
    """
    distributed = needs_dask()
    inputs = list(inputs)
    found = find_inputs(inputs, exclude=outdir)
    if not found:
        raise OptionError("no surface found in the inputs")
    out = _output_folder(outdir)
    job = dict(job or {})
    previous = {r["input"]: r for r in read_manifest(out / "manifest.csv")} if resume else {}
    if not resume and (out / "manifest.csv").exists():
        (out / "manifest.csv").unlink()  # (a fresh batch: a fresh manifest)
    jobs, skipped = _plan(found, out, fmt, job, texture, flatten, previous)
    manifest = _Manifest(out / "manifest.csv", [] if not resume else list(previous.values()))
    total, count = len(found), 0
    for row in skipped:
        manifest.rows[row["input"]] = row
        count += 1
        if progress:
            progress(row, count, total)
    own = client is None and bool(jobs)
    cluster, futures = None, []
    before = _clusters()
    try:
        if own:
            cluster = local_cluster(workers)
            client = distributed.Client(cluster)
        elif client is None and jobs:
            raise OptionError("no client to run the batch on")
        futures = [client.submit(map_one, *job, pure=False, key=f"conformap-map-{i}") for i, job in enumerate(jobs)]
        job_of = {f.key: job for f, job in zip(futures, jobs, strict=True)}
        for fut in distributed.as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # (not the surface's error, which map_one reports: e.g. a worker killed
                # again and again, distributed.KilledWorker): that task fails alone
                path, target, args, _ = job_of[fut.key]
                row = _row(path, target, args, status="failed", error=f"{type(exc).__name__}: {exc}")
            manifest.add(row)
            count += 1
            if progress:
                progress(row, count, total)
    except BaseException as exc:  # (Ctrl-C, a signal, a failing progress callback: what is done is kept)
        # (counted from the rows the manifest is rewritten with below: an interrupt between a row and
        # the count must not make the two disagree)
        done = sum(str(b.path) in manifest.rows for b in found)
        exc.left = f"{done} of {total} surfaces done, in {out / 'manifest.csv'} (--resume goes on)"  # type: ignore[attr-defined]
        raise
    finally:
        _stop(client, cluster, futures, own)
        _forget_half_started(before)
        rows = manifest.close([str(b.path) for b in found])
    return rows


def _output_folder(outdir: str | os.PathLike) -> Path:
    """The batch's output folder, made if missing; an OptionError for a file or a folder that cannot be made."""
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise OptionError(f"{out} is a file: a batch writes into a folder (-o OUTDIR)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OptionError(f"cannot make the output folder {out}: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OptionError(f"cannot write into the output folder {out}")
    return out


def _clusters() -> set:
    """The Dask clusters of this process (distributed closes them at exit)."""
    from distributed.deploy.spec import SpecCluster

    return set(SpecCluster._instances)


def _forget_half_started(before: set) -> None:
    """Close the clusters made since ``before`` and take them off distributed's list to close at
    exit: one stopped while it started cannot be closed, and at exit it would print a traceback."""
    from distributed.deploy.spec import SpecCluster

    for c in _clusters() - before:
        try:
            c.close()
        except Exception:  # noqa: BLE001, S110 (AssertionError: Status.init)
            pass
        SpecCluster._instances.discard(c)


def _stop(client: Any, cluster: Any, futures: list, own: bool) -> None:
    """Close the batch's own client and cluster (either may be missing: stopped while Dask
    started), or cancel its tasks on the user's cluster. A Dask stopped half-started may fail to
    close (distributed's ``AssertionError: Status.init``): that is not the batch's error."""
    steps = [getattr(client, "close", None), getattr(cluster, "close", None)] if own else []
    if not own and client is not None and futures:
        steps.append(lambda: client.cancel(futures))  # (nothing left running on the user's cluster)
    for step in steps:
        if step is not None:
            try:
                step()
            except Exception:  # noqa: BLE001, S110
                pass
