"""Lazy import of optional dependencies with an install hint."""

from __future__ import annotations

import importlib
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
        return importlib.import_module(module)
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
        return importlib.import_module(module)
    except ImportError as exc:
        what = feature or "this feature"
        raise MissingDependencyError(
            f"{what} needs '{package or module}', which is not installed; "
            f"install with: pip install 'conformap[{extra}]'"
        ) from exc
