"""What each stage of a map did: a typed record (:class:`Step`) of a kind (:class:`StepKind`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any


class StepKind(str, Enum):
    """What a :class:`Step` did: each stage of a map has its own kind (its value is the step's name)."""

    SOLVE = "solve"
    PROJECT = "project"
    CORRECTION = "puncture correction"
    FLIP_REPAIR = "flip repair"
    FINAL_REPAIR = "flip repair after normalisation"
    REFINEMENT_SKIPPED = "refinement skipped"
    ANGLE_REFINEMENT = "angle refinement"
    ANGLE_GAUGE = "angle gauge"
    GAUGE_REFINEMENT = "gauge refinement"
    MEAN_ERROR_REFINEMENT = "mean-error refinement"
    AREA_REFINEMENT = "area refinement"
    POLISH = "worst-corner polish"
    ANGLE_NORMALISATION = "angle normalisation"
    MEDIAN_NORMALISATION = "median normalisation"
    AREA_NORMALISATION = "area normalisation"
    ROTATION = "rotation"
    POLES = "poles"
    ANGLE_DILATION = "angle normalisation about the poles"
    AREA_DILATION = "area normalisation about the poles"
    DISK_START = "disk start"
    PLANE_START = "plane start"
    MEAN_ERROR_SKIPPED = "mean-error refinement skipped"
    BALANCE = "balance"
    BALANCE_SKIPPED = "balance skipped"


@dataclass(frozen=True)
class Step:
    """What one stage of a map did.

    Attributes
    ----------
    kind : StepKind
        The stage (``StepKind.SOLVE``, ``StepKind.FLIP_REPAIR``, ...); ``name`` is its value.
    seconds : float
    before, after : dict of str to float
        The figures the stage changes (flipped triangles, energy, mean angle error, ...).
    kept : bool
        False when the stage's result was measured worse and thrown away.
    iterations : int or None
        Refinement steps taken (steps count against ``refine_iterations`` whether kept or not).
    stopped : str or None
        Why a refinement stopped (``"converged"``, ``"iterations"``, ``"line search"``, ...).
    detail : dict
        Anything else worth reporting (patch sizes, pole vertices, ...), JSON-ready.
    timing : str
        The ``SphereMap.timings`` entry its seconds count towards.
    info : RefineInfo, RepairInfo, SolveInfo or None
        The stage's detailed record, not serialised.
    """

    kind: StepKind
    seconds: float = 0.0
    before: Mapping[str, float] = field(default_factory=dict)
    after: Mapping[str, float] = field(default_factory=dict)
    kept: bool = True
    iterations: int | None = None
    stopped: str | None = None
    detail: Mapping[str, Any] = field(default_factory=dict)
    timing: str = "refine"
    info: Any = None

    @property
    def name(self) -> str:
        """The stage's name, as reports print it."""
        return self.kind.value

    def __str__(self) -> str:
        return f"{self.name} ({self.seconds:.3g} s)"

    def to_dict(self) -> dict[str, Any]:
        """The step's fields as JSON-ready values (``info`` left out)."""
        return {
            "name": self.name,
            "seconds": float(self.seconds),
            "before": {k: float(v) for k, v in self.before.items()},
            "after": {k: float(v) for k, v in self.after.items()},
            "kept": self.kept,
            "iterations": self.iterations,
            "stopped": self.stopped,
            "detail": dict(self.detail),
        }
