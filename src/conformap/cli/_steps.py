"""The map report's ``step:`` lines: one formatter per :class:`~conformap.StepKind`.

A step arrives as its JSON-ready dict (:meth:`conformap.maps.steps.Step.to_dict`, the form the
report holds); the library records figures only, and the wording lives here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from conformap.maps.steps import StepKind

Record = dict[str, Any]


def _not_kept(st: Record) -> str:
    return "" if st["kept"] else "; not kept"


def _change(st: Record, key: str, unit: str = "") -> str:
    return f"{st['before'][key]:.4g} -> {st['after'][key]:.4g}{unit}"


#: A refinement's figure: its words, its key in ``before`` and ``after``, its unit.
ENERGY = ("energy", "energy", "")
ANGLE_MEAN = ("mean angle error", "angle_mean_deg", " deg")
LOG_AREA_MEAN = ("mean |log area ratio|", "log_area_mean_abs", "")
LENGTH_ERROR = ("length error", "length_error", "")
BALANCE_FIGURES = (LOG_AREA_MEAN, ANGLE_MEAN, LENGTH_ERROR)


def _refinement(label: str, *figures: tuple[str, str, str]) -> Callable[[Record], str]:
    """The line of a descent: its steps, each figure before -> after, why it stopped, whether kept."""

    def line(st: Record) -> str:
        changes = ", ".join(f"{words} {_change(st, key, unit)}" for words, key, unit in figures)
        return f"{label}: {st['iterations']} steps, {changes} ({st['stopped']}){_not_kept(st)}"

    return line


def _correction(st: Record) -> str:
    d = st["detail"]
    return (
        f"puncture correction: mean angle error {_change(st, 'angle_mean_deg', ' deg')} "
        f"({d['held']} vertices far from the puncture held, {d['re_solved']} re-solved){_not_kept(st)}"
    )


def _repair(st: Record) -> str:
    d = st["detail"]
    rings = f", {d['rings']} rings" if st["name"] == StepKind.FLIP_REPAIR.value else ""
    return f"{st['name']}: {_change(st, 'flipped')} flipped triangles ({d['patch_vertices']} vertices re-solved{rings})"


def _angle_gauge(st: Record) -> str | None:
    if not st["kept"]:
        return None
    d = st["detail"]
    chosen = "the Moebius map of least angle energy"
    if d["gauge"] == "centroid directions":
        chosen = (
            f"the Moebius map towards the centroid directions (mean angle error "
            f"{d['mean_angle_deg']:.4g} deg; least energy's {d['least_energy_mean_angle_deg']:.4g})"
        )
    where = "all faces" if d["faces_sampled"] == d["faces"] else f"{d['faces_sampled']} sampled faces"
    return f"angle gauge: {chosen}, energy {_change(st, 'energy')} on {where}"


def _polish(st: Record) -> str:
    d = st["detail"]
    head = f"worst-corner polish: {d['faces']} faces off by more than {d['threshold_deg']:g} deg, "
    if d["vertices"] == 0:  # (their patch would hold more than half the mesh)
        return head + "too many for a patch of their own; not polished"
    return head + (
        f"{d['vertices']} vertices around them refined in {d['steps']} steps, max angle error "
        f"{_change(st, 'angle_max_deg', ' deg')}{_not_kept(st)}"
    )


def _rotation(st: Record) -> str:
    d = st["detail"]
    about = " about the polar axis" if d["axis"] == "z" else ""
    return (
        f"orientation: rotated{about} to match each vertex's direction "
        f"from the centroid, mean angle {d['orientation_fit_deg']:.1f} deg"
    )


def _poles(st: Record) -> str:
    d = st["detail"]
    rest = f"south {d['south']}, meridian {d['meridian']} (Moebius)"
    if "face" not in d:
        return f"poles: north {d['north']}, {rest}"
    bary = [round(b, 6) for b in d["barycentric"]]
    return f"poles: north point in face {d['face']} (barycentric {bary}), {rest}"


def _disk_start(st: Record) -> str:
    d = st["detail"]
    if "flipped_cotangent" not in d:
        return f"disk start: harmonic (cotangent weights), {d['flipped']} flipped"
    return (
        f"disk start: harmonic, {d['flipped_cotangent']} flipped with cotangent weights "
        f"-> {d['flipped']} with clamped weights"
    )


def _plane_start(st: Record) -> str:
    d = st["detail"]
    if "flipped_lscm" not in d:
        return f"plane start: least-squares conformal map, {d['flipped']} flipped"
    return f"plane start: least-squares conformal map folds {d['flipped_lscm']} triangles; starting from the disk map"


def _mean_error_skipped(st: Record) -> str:
    d = st["detail"]
    return (
        f"mean-error refinement skipped: the angle refinement gained {100 * d['gain']:.2g}% "
        f"(below {100 * d['threshold']:g}%): the start was already close to its best"
    )


#: The ``step:`` line of each kind; kinds absent (the paper's own solve and projection, the
#: median normalisation, which the report's figures show) have none.
FORMATS: dict[StepKind, Callable[[Record], str | None]] = {
    StepKind.CORRECTION: _correction,
    StepKind.FLIP_REPAIR: _repair,
    StepKind.FINAL_REPAIR: _repair,
    StepKind.REFINEMENT_SKIPPED: lambda st: "refinement skipped: the map still has flipped triangles",
    StepKind.ANGLE_REFINEMENT: _refinement("angle refinement", ENERGY),
    StepKind.ANGLE_GAUGE: _angle_gauge,
    StepKind.GAUGE_REFINEMENT: _refinement("refinement after the gauge", ENERGY),
    StepKind.MEAN_ERROR_REFINEMENT: _refinement("mean-error refinement", ANGLE_MEAN),
    StepKind.AREA_REFINEMENT: _refinement("area refinement", LOG_AREA_MEAN, ANGLE_MEAN),
    StepKind.POLISH: _polish,
    StepKind.ANGLE_NORMALISATION: lambda st: f"angle normalisation: angle energy {_change(st, 'energy')} (Moebius)",
    StepKind.AREA_NORMALISATION: lambda st: (
        f"area normalisation: mean |log area ratio| {_change(st, 'log_area_mean_abs')} (Moebius)"
    ),
    StepKind.ROTATION: _rotation,
    StepKind.POLES: _poles,
    StepKind.ANGLE_DILATION: lambda st: f"{st['name']}: {_change(st, 'value')} (dilation)",
    StepKind.AREA_DILATION: lambda st: f"{st['name']}: {_change(st, 'value')} (dilation)",
    StepKind.DISK_START: _disk_start,
    StepKind.PLANE_START: _plane_start,
    StepKind.MEAN_ERROR_SKIPPED: _mean_error_skipped,
    StepKind.BALANCE: lambda st: _refinement(f"balance {st['detail']['balance']:g}", *BALANCE_FIGURES)(st),
    StepKind.BALANCE_SKIPPED: lambda st: (
        f"balance {st['detail']['balance']:g} skipped: the map still has flipped triangles"
    ),
}


def step_line(st: Record) -> str | None:
    """The report line of one step (a :meth:`~conformap.maps.steps.Step.to_dict` record), or None."""
    fmt = FORMATS.get(StepKind(st["name"]))
    return None if fmt is None else fmt(st)


def step_lines(steps: list[Record]) -> list[str]:
    """The report lines of the steps that have one, in order."""
    return [line for line in map(step_line, steps) if line is not None]
