"""Lazy import of optional dependencies with an install hint."""

from __future__ import annotations

import contextlib
import importlib
import signal
import sys
import threading
from collections.abc import Iterator
from types import ModuleType

from conformap._exceptions import MissingDependencyError


def installed(module: str) -> ModuleType | None:
    """Import ``module``, or None when it is not installed (for extras with a fallback).

    Examples
    --------
    >>> installed("conformap_no_such_module") is None
    True
    """
    try:
        return _import(module)
    except ImportError:
        return None


def require(module: str, *, extra: str, package: str | None = None, feature: str = "") -> ModuleType:
    """Import ``module`` or raise :class:`MissingDependencyError` naming the extra.

    Parameters
    ----------
    module : str
        Importable module name, e.g. ``"meshio"``.
    extra : str
        The conformap extra that installs it, e.g. ``"io"``.
    package : str, optional
        PyPI name when it differs from ``module``.
    feature : str, optional
        What needs it, for the message.
    """
    try:
        return _import(module)
    except ImportError as exc:
        what = feature or "this feature"
        raise MissingDependencyError(
            f"{what} needs '{package or module}', which is not installed; "
            f"install with: pip install 'conformap[{extra}]'"
        ) from exc


#: The signals held back while an extension's native code loads or runs.
_HELD = (signal.SIGINT, signal.SIGTERM, *((signal.SIGHUP,) if hasattr(signal, "SIGHUP") else ()))


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block ends, then hand them to their usual handlers.

    A signal inside VTK's loading or rendering crashed the process or came back as an ImportError
    naming a VTK module: its Python handler raised inside native code. Held (the handler replaced
    by one that notes it), it arrives right after as a plain KeyboardInterrupt (main thread only;
    elsewhere signals are not handled anyway).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: came.append(signum)) for sig in _HELD}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for signum in came[:1]:
            handler = previous[signum]
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)


def _import(module: str) -> ModuleType:
    """``importlib.import_module`` with signals held (:func:`held_signals`)."""
    if module in sys.modules:
        return importlib.import_module(module)
    with held_signals():
        return importlib.import_module(module)
