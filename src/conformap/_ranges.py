"""Numeric options checked against their ranges before any work, each error one line naming the
option and what it allows (:func:`in_range`)."""

from __future__ import annotations

import math
from typing import Any

from conformap._exceptions import OptionError

#: The pixels a rendered panel may have on a side: enough for print, little enough to fit in memory.
PIXELS = (16, 8192)


def _number(value: Any) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return None


def in_range(
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    integer: bool = False,
    nonzero: bool = False,
) -> Any:
    """``value`` itself if it is a finite number in ``[low, high]`` (an integer with ``integer``,
    not 0 with ``nonzero``); else an :class:`~conformap.OptionError` naming ``name`` and the range.

    Examples
    --------
    >>> in_range("--radius", 2.5, 1e-30, 1e30)
    2.5
    >>> in_range("--radius", float("nan"), 1e-30, 1e30)
    Traceback (most recent call last):
    ...
    conformap._exceptions.OptionError: --radius must be a number from 1e-30 to 1e+30, got nan
    """
    x = _number(value)
    ok = x is not None and math.isfinite(x) and not isinstance(value, bool)
    ok = ok and (not integer or float(x).is_integer()) and (low is None or x >= low) and (high is None or x <= high)
    ok = ok and not (nonzero and x == 0)
    if ok:
        return value
    kind = "an integer" if integer else "a number"
    if low is not None and high is not None:
        allowed = f"{kind} from {low:g} to {high:g}"
    elif low is not None:
        allowed = f"{kind} of at least {low:g}"
    elif high is not None:
        allowed = f"{kind} of at most {high:g}"
    else:
        allowed = f"a finite {kind.split(' ', 1)[1]}"
    allowed += ", not 0" if nonzero else ""
    raise OptionError(f"{name} must be {allowed}, got {value!r}")


def image_size(name: str, size: Any) -> tuple[int, int]:
    """A (width, height) in pixels within :data:`PIXELS` on each side."""
    try:
        w, h = size
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be two integers (width, height), got {size!r}") from None
    return int(in_range(name, w, *PIXELS, integer=True)), int(in_range(name, h, *PIXELS, integer=True))
