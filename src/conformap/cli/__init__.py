"""The ``conformap`` command: one module per subcommand, each with ``add_args`` and ``run``.

Only :func:`main` turns a :class:`~conformap.ConformapError` (bad input, bad options,
a failed solve or write) into one line on stderr and exit code 2; library code never
prints or exits, and any other exception is a bug, shown with its traceback.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import signal
import sys
import threading
from collections.abc import Sequence

from conformap._exceptions import ConformapError

__all__ = ["main", "entry"]

#: The subcommands in the order --help lists them, each a module of this package. They are imported
#: by :func:`build_parser`, inside :func:`main`'s handlers: the entry point itself loads no numpy,
#: so Ctrl-C while the command starts is one line and exit 130, not a traceback.
SUBCOMMAND_NAMES = (
    "map", "check", "repair", "batch", "texture", "bake", "render", "flatten", "view", "demo", "gallery",
)  # fmt: skip


def subcommands() -> dict:
    """The subcommand modules by name (imported on first call)."""
    return {name: importlib.import_module(f".{name}", __name__) for name in SUBCOMMAND_NAMES}


def _plain(doc: str | None) -> str | None:
    """A module docstring as help text: without reStructuredText's double backticks."""
    return None if doc is None else doc.replace("``", "")


class _Parser(argparse.ArgumentParser):
    """argparse's parser whose usage errors are one line (and exit 2), as every other error is."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from conformap import __version__
    from conformap.cli._report import glossary

    parser = _Parser(
        prog="conformap",
        description="Conformal maps of triangle surfaces: closed genus-0 ones onto the unit sphere, disks "
        "(one boundary loop) onto the unit disk or the plane; textures, flat maps and figures from them.",
    )
    parser.add_argument("--version", action="version", version=f"conformap {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, mod in subcommands().items():
        epilog = glossary() if getattr(mod, "REPORTS_A_MAP", False) else None
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=_plain(mod.__doc__),
            epilog=epilog,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_args(p)
        p.set_defaults(func=mod.run)
    return parser


class Terminated(BaseException):
    """SIGTERM or SIGHUP, raised where the process is so writes clean up as on Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _terminate(signum: int, frame) -> None:
    raise Terminated(signum)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (0 ok, 1 invalid mesh for ``check``, 2 unusable input,
    130 on Ctrl-C, 128 + the signal on SIGTERM or SIGHUP; an interrupted write leaves no file behind)."""
    try:
        parser = build_parser()
    except KeyboardInterrupt:
        print("conformap: interrupted while starting; nothing done", file=sys.stderr)
        return 130
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # (--help, --version, or a usage error already said in one line)
        return int(exc.code or 0)
    previous = {}
    if threading.current_thread() is threading.main_thread():  # (signals reach the main thread only)
        for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            if sig is not None:
                previous[sig] = signal.signal(sig, _terminate)
    try:
        return int(args.func(args))
    except ConformapError as exc:
        _json_error(args, exc)
        print(f"conformap {args.command}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"conformap {args.command}: interrupted; {_what_was_written(exc)}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # (the report piped into `head`, which has closed the pipe): not an error
        _quiet_stdout()
        return 141
    except OSError as exc:  # (the machine's, not the input's: a full disk or /dev/full for stdout, a name too long)
        where = f" ({exc.filename})" if exc.filename else ""
        _quiet_stdout()
        print(f"conformap {args.command}: error: {type(exc).__name__}: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except Terminated as exc:
        name = signal.Signals(exc.signum).name
        print(f"conformap {args.command}: stopped by {name}; {_what_was_written(exc)}", file=sys.stderr)
        return 128 + exc.signum
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _json_error(args: argparse.Namespace, exc: BaseException) -> None:
    """With ``--json``, the error on stdout too, as JSON (``{"error": {"type": ..., "message": ...}}``)."""
    if getattr(args, "json", False):
        import json

        try:
            print(json.dumps({"error": {"type": type(exc).__name__, "message": str(exc)}}, indent=2), flush=True)
        except OSError:
            _quiet_stdout()


def _quiet_stdout() -> None:
    """Point stdout at the null device: Python's own flush at exit would fail again."""
    try:
        sys.stdout.flush()
    except OSError:
        pass
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # (a test's captured stdout has no descriptor)
        pass


def _what_was_written(exc: BaseException) -> str:
    """What a signal left: the output set's files already in place (an exception's ``written``,
    :class:`conformap.io.outputs.OutputSet`), a batch's surfaces done (its ``left``), or nothing;
    never a partial file."""
    left = getattr(exc, "left", None)  # (a batch: how many surfaces are done)
    if left:
        return left
    written = getattr(exc, "written", None)
    if written:
        return f"{len(written)} file{'s' if len(written) > 1 else ''} written, complete: {', '.join(written)}"
    return "no output written"


def entry() -> int:
    """The ``conformap`` command's entry point (and ``python -m conformap``'s): :func:`main`, then
    Python's exit without its last garbage collection.

    Exiting, Python collects every object it still tracks, numba's and scipy's registries among
    them, which takes a noticeable part of a short command's time. The objects frozen
    here are the process's own, its output already written and closed; their memory goes back with
    the process. (Not in :func:`main`, which tests and other Python code call and go on after.)

    After a Ctrl-C the process ends here with 130 once the exit handlers have run: CPython ends a
    process by SIGINT instead when the interrupt came inside an import's C code, however it was
    handled. Once :func:`main` has returned, a late Ctrl-C or SIGTERM is ignored: what it did is
    complete, and its exit status stands.
    """
    code = main()
    gc.freeze()
    for sig in (signal.SIGINT, signal.SIGTERM):  # (the work is done: a late Ctrl-C changes no exit status)
        signal.signal(sig, signal.SIG_IGN)
    if code == 130:
        import atexit

        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(130)
    return code
