"""The files one command writes, as one unit: :class:`OutputSet`.

Every output is planned before any work and checked then (not an input, not written twice, its
folder there and writable, an existing file not read-only); each is written into a hidden
staging folder beside its target; :meth:`OutputSet.commit` puts them all in place at the end. A
failure or a signal before or during the commit leaves every old file as it was and no new
one: the renames run with SIGINT, SIGTERM and SIGHUP held until they are done, and a signal
that came meanwhile is raised after them with the exception's ``written`` naming the files now
in place. A file replaced keeps its mode.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path

from conformap._exceptions import MeshWriteError
from conformap.io.files import check_writable, read_only

#: The signals held while a set's files are renamed into place.
HELD_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


def _same_file(a: Path, b: Path) -> bool:
    if os.path.abspath(a) == os.path.abspath(b):
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


class OutputSet:
    """The files one command writes, planned, checked, staged and committed together.

    Parameters
    ----------
    inputs : iterable of paths
        The files the command reads: no output may be one of them.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     out = OutputSet()
    ...     a, b = out.plan(pathlib.Path(d) / "a.txt"), out.plan(pathlib.Path(d) / "b.txt")
    ...     _ = out.path(a).write_text("A"), out.path(b).write_text("B")
    ...     [p.name for p in out.commit()], sorted(q.name for q in pathlib.Path(d).iterdir())
    (['a.txt', 'b.txt'], ['a.txt', 'b.txt'])
    """

    def __init__(self, inputs: Iterable[str | os.PathLike | None] = ()):
        self.inputs = [Path(p) for p in inputs if p]
        self.planned: dict[Path, str] = {}
        self.written: list[Path] = []
        self._staging: dict[Path, Path] = {}

    def plan(self, path: str | os.PathLike, what: str = "file") -> Path:
        """Add ``path`` to the set (``what`` names it in errors), checked now.

        Raises
        ------
        MeshWriteError
            A path that is an input, already in the set, a folder, a read-only file, or in a
            folder that is missing or cannot be written.
        """
        p = Path(path)
        for q, w in self.planned.items():
            if _same_file(p, q):
                raise MeshWriteError(f"{p}: this command would write it twice ({w} and {what}); choose other names")
        for k in self.inputs:
            if _same_file(p, k):
                raise MeshWriteError(f"{p}: refusing to overwrite the input ({k}); choose another output name")
        if p.is_dir():
            raise MeshWriteError(f"{p}: is a folder; give a file name")
        if p.exists() and read_only(p):
            raise MeshWriteError(f"{p}: is read-only; refusing to replace it (make it writable or choose another name)")
        check_writable(p)
        self.planned[p] = what
        return p

    def path(self, target: str | os.PathLike) -> Path:
        """Where to write the planned ``target`` now: a file of the same name in the staging folder
        beside it (its suffix kept, so writers that go by the name see the target's)."""
        t = Path(target)
        if t not in self.planned:
            raise ValueError(f"{t} is not planned in this output set")
        folder = t.parent
        if folder not in self._staging:
            try:
                self._staging[folder] = Path(tempfile.mkdtemp(dir=folder if str(folder) else ".", prefix=".conformap-"))
            except OSError as exc:
                raise MeshWriteError(f"{t}: cannot write in folder {folder}: {exc.strerror or exc}") from None
        return self._staging[folder] / t.name

    def commit(self) -> list[Path]:
        """Put every staged file in place, all or none; the paths now written, in plan order.

        Raises
        ------
        MeshWriteError
            If a rename fails: the files placed are taken back and the old ones restored.
        """
        staged = [(t, self._staging[t.parent] / t.name) for t in self.planned if t.parent in self._staging]
        staged = [(t, s) for t, s in staged if s.exists()]
        try:
            with _signals_held() as held:
                self._replace(staged)
        finally:
            self.discard()
        for sig in held:
            try:
                signal.raise_signal(sig)
            except BaseException as exc:
                exc.written = [str(p) for p in self.written]  # type: ignore[attr-defined]
                raise
        return list(self.written)

    def _replace(self, staged: list[tuple[Path, Path]]) -> None:
        placed: list[Path] = []
        backups: list[tuple[Path, Path]] = []
        try:
            for t, s in staged:
                if t.exists():
                    os.chmod(s, stat.S_IMODE(t.stat().st_mode))  # (a file replaced keeps its mode)
                    backup = s.with_name(f".old.{s.name}")
                    try:
                        os.link(t, backup)
                    except OSError:  # (a file system without hard links)
                        shutil.copy2(t, backup)
                    backups.append((t, backup))
                os.replace(s, t)
                placed.append(t)
        except OSError as exc:
            for t in placed:
                with contextlib.suppress(OSError):
                    os.unlink(t)
            for t, backup in backups:
                with contextlib.suppress(OSError):
                    os.replace(backup, t)
            raise MeshWriteError(
                f"{t}: cannot put the output in place ({exc.strerror or exc}); nothing written"
            ) from None
        self.written = placed

    def discard(self) -> None:
        """Remove the staging folders and whatever is left in them."""
        for folder in self._staging.values():
            shutil.rmtree(folder, ignore_errors=True)
        self._staging.clear()

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        self.discard()
        if exc is not None:  # (what of the set is in place: the command's message names it)
            with contextlib.suppress(AttributeError, TypeError):
                exc.written = [str(p) for p in self.written]


@contextlib.contextmanager
def _signals_held() -> Iterator[list[int]]:
    """Hold :data:`HELD_SIGNALS` (recorded, not acted on) while the block runs; yields those that came.

    Only the main thread sets signal handlers; elsewhere the block runs as it is (signals reach
    the main thread only, so a worker's renames are not cut by them).
    """
    came: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield came
        return
    previous = {}
    for sig in HELD_SIGNALS:
        previous[sig] = signal.signal(sig, lambda signum, frame: came.append(signum))
    try:
        yield came
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def write_all(files: list[tuple[str | os.PathLike, bytes, str]], *, keep: tuple = ()) -> list[Path]:
    """Write several files as one :class:`OutputSet`: all of them, or none new and none replaced.

    Parameters
    ----------
    files : list of (path, data, what)
        ``what`` names the format in errors.
    keep : tuple of paths
        Files the set must not overwrite (the user's input mesh and image).

    Returns
    -------
    list of pathlib.Path, in the order given

    Raises
    ------
    MeshWriteError
        A path that is one of ``keep``, a folder that cannot be written, or a failed write.
    """
    with OutputSet(keep) as out:
        for path, _, what in files:
            out.plan(path, what)
        for path, data, what in files:
            try:
                out.path(path).write_bytes(data)
            except OSError as exc:
                raise MeshWriteError(f"{path}: cannot write {what}: {type(exc).__name__}: {exc}") from None
        return out.commit()
