"""The options of a sphere map, checked once: :class:`MapOptions`.

Every rule between options lives in :meth:`MapOptions.__post_init__`: the defaults
that depend on the method, ``north`` against ``north_point``, ``south`` and
``meridian`` needing a north pole, budgets that a method ignores. The API
(:func:`conformap.sphere_map`, :meth:`conformap.SphereMapper.map`) and every command
that maps (``conformap map``, ``texture``, ``render``) build one; the commands' flags,
choices and help come from :data:`CLI_FIELDS`, kept to the fields by the tests.

Examples
--------
>>> MapOptions().normalize, MapOptions(method="paper").normalize
('angle', 'median')
>>> MapOptions(south=3)
Traceback (most recent call last):
...
conformap._exceptions.OptionError: south and meridian need a north pole: give north (or north_point) too
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from conformap._exceptions import OptionError
from conformap.linalg.solve import SOLVERS

__all__ = ["MapOptions", "METHODS", "NORMALIZE", "QUALITIES", "SOLVERS", "CLI_FIELDS", "refine_schedule"]

METHODS = ("conformal", "paper")
NORMALIZE = ("angle", "median", "area")
QUALITIES = ("fast", "balanced", "best")

#: The refinement passes of each quality preset and their steps: the angle refinement, the
#: refinement after the angle gauge (run only where the gauge moved the angle energy, on coarse
#: meshes: ``stages.GAUGE_REFINE_CHANGE``), the mean-error refinement, and (``normalize="area"``
#: without poles) the area refinement. ``fast`` runs one short pass (each pass factorises its
#: preconditioner once): the angle pass, whose quartic guard bounds the worst corner, with the
#: worst-corner polish after it (:func:`conformap.refine.polish_worst`, on every preset) for the
#: isolated hot spots; its steps are the fewest that keep fast's mean and worst corner below the
#: peer's on the shared meshes (the tuning page of the documentation gives the figures).
#: ``balanced`` (the default) ends close to ``best``'s mean in a fraction of its steps. ``best``
#: gives the extra steps to the mean-error pass: a long first pass runs triangles up against
#: flipping and stalls what follows.
QUALITY_STEPS = {
    "fast": {"angle": 4, "area": 15},
    "balanced": {"angle": 20, "gauge": 10, "mean-error": 20, "area": 20},
    "best": {"angle": 20, "gauge": 10, "mean-error": 220, "area": 100},
}
#: Plain preconditioned steps at most before the refinement's L-BFGS ones, by preset (the others
#: take them until one gains less than 1%, :data:`conformap.refine.QN_SWITCH`). Where near-degenerate
#: triangles cut every plain step short, plain steps would spend a short pass; the L-BFGS pairs
#: gathered meanwhile go round the wall. Not for the presets whose long passes follow the angle
#: pass, which such an angle pass stalls.
QUALITY_MAX_PLAIN = {"fast": 3}
#: The Gauss-Newton steps at most of the trade of angle for area (``balance`` above 0), by preset.
BALANCE_STEPS = {"fast": 10, "balanced": 30, "best": 100}


@dataclass(frozen=True)
class MapOptions:
    """What a sphere map should do; validated and completed on construction.

    Parameters
    ----------
    method : {"conformal", "paper"}
        ``"conformal"`` (default): the paper's map, flips repaired, the angle error minimised
        on the sphere; ``"paper"``: the paper's map alone, orientation corrected.
    normalize : {"angle", "median", "area"}, optional
        The Moebius gauge; default ``"angle"`` for ``"conformal"``, ``"median"`` for ``"paper"``.
    puncture : int, optional
        Face that goes to the north pole before any gauge (default: chosen from the mesh; with
        ``method="paper"`` next to ``north``).
    north, south, meridian : int, optional
        Vertices for the poles and the prime meridian.
    north_point : (3,) floats, optional
        A surface point for the north pole instead of ``north``.
    solver : {"auto", "direct", "cg", "amg"}
        The linear solver (default ``"auto"``: see :func:`conformap.linalg.solve.resolve_solver`).
    quality : {"fast", "balanced", "best"}, optional
        How much refinement the conformal method does (default ``"balanced"``): the steps per
        pass in :data:`QUALITY_STEPS` (``fast`` 4 steps in all, in one pass, ``balanced`` 50,
        ``best`` 250; with ``normalize="area"`` 19, 70, 350), then the worst-corner polish
        (:func:`conformap.refine.polish_worst`: up to its own 20 steps on the patches around
        corners off by more than 40 degrees, not counted here). At balance 1 the conformal start
        is refined as ``fast`` refines (the stretch-energy steps replace its angles) and the
        quality gives the trade's steps. Not for ``"paper"``.
    refine_iterations : int, optional
        Most refinement steps over the whole mesh in all (``"conformal"`` only), instead of the
        quality's; 0 skips refinement, the polish too.
    balance : float in [0, 1]
        From conformal (0, the default) to area-preserving (1): the share of the conformal map's
        mean absolute log area ratio to remove at the least angle error, after the gauge
        (:func:`conformap.refine.trade_angle_for_area`, up to :data:`BALANCE_STEPS` steps), the
        poles and orientation kept (``"conformal"`` only).
    literal_orientation : bool
        The paper's ``z = x + iy`` verbatim, a mirrored map (``"paper"`` only).

    Raises
    ------
    OptionError
        For a value out of its choices or a combination that does not make sense.
    """

    method: str = "conformal"
    normalize: str | None = None
    puncture: int | None = None
    north: int | None = None
    north_point: tuple[float, float, float] | None = None
    south: int | None = None
    meridian: int | None = None
    solver: str = "auto"
    quality: str | None = None
    refine_iterations: int | None = None
    balance: float = 0.0
    literal_orientation: bool = False

    def __post_init__(self) -> None:
        choose = self._choose
        choose("method", METHODS)
        choose("solver", SOLVERS)
        conformal = self.method == "conformal"
        if self.normalize is None:
            object.__setattr__(self, "normalize", "angle" if conformal else "median")
        choose("normalize", NORMALIZE)
        self._check_indices()
        self._check_poles()
        if self.literal_orientation and conformal:
            raise OptionError("literal_orientation is only for method='paper'")
        self._check_balance()
        self._resolve_budget()

    def _choose(self, name: str, choices: tuple[str, ...]) -> None:
        value = getattr(self, name)
        if value not in choices:
            raise OptionError(f"unknown {name} {value!r}; choose one of {', '.join(choices)}")

    def _check_indices(self) -> None:
        for name in ("puncture", "north", "south", "meridian"):
            value = getattr(self, name)
            if value is not None:
                if not _whole(value):
                    raise OptionError(f"{name} must be an index (an integer), got {value!r}")
                object.__setattr__(self, name, int(value))
                if value < 0:
                    raise OptionError(f"{name} must be >= 0, got {value}")

    def _check_poles(self) -> None:
        if self.north_point is not None:
            if self.north is not None:
                raise OptionError("give north or north_point, not both")
            point = np.asarray(self.north_point, dtype=float).ravel()
            if point.shape != (3,) or not np.all(np.isfinite(point)):
                shown = np.asarray(self.north_point).tolist()
                raise OptionError(f"north point must be three finite numbers, got {shown}")
            object.__setattr__(self, "north_point", tuple(float(x) for x in point))
        if not self.has_poles and (self.south is not None or self.meridian is not None):
            raise OptionError("south and meridian need a north pole: give north (or north_point) too")
        given = [v for v in (self.north, self.south, self.meridian) if v is not None]
        if len(set(given)) < len(given):
            raise OptionError(f"north, south and meridian must be three different vertices, got {given}")

    def _resolve_budget(self) -> None:
        if self.method != "conformal":
            if self.refine_iterations:
                raise OptionError(
                    f"refine_iterations={self.refine_iterations} is a budget of the conformal method; "
                    "method='paper' does no refinement"
                )
            if self.quality is not None:
                raise OptionError(
                    f"quality={self.quality!r} is a preset of the conformal method; method='paper' does no refinement"
                )
            object.__setattr__(self, "refine_iterations", 0)
            return
        if self.quality is None:
            object.__setattr__(self, "quality", "balanced")
        self._choose("quality", QUALITIES)
        if self.refine_iterations is None:
            steps = sum(QUALITY_STEPS[self.refine_preset][name] for name in self.refine_passes)
            object.__setattr__(self, "refine_iterations", steps)
        value = self.refine_iterations
        if not _whole(value) or value < 0:
            raise OptionError(f"refine_iterations must be an integer >= 0, got {value!r}")
        object.__setattr__(self, "refine_iterations", int(value))

    def _check_balance(self) -> None:
        value = self.balance
        try:
            ok = not isinstance(value, (bool, str)) and 0.0 <= float(value) <= 1.0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise OptionError(f"balance must be a number from 0 (conformal) to 1 (area-preserving), got {value!r}")
        object.__setattr__(self, "balance", float(value))
        if self.balance and self.method != "conformal":
            raise OptionError(f"balance={self.balance:g} trades the conformal method's angles; method='paper' has none")

    @property
    def has_poles(self) -> bool:
        """Whether a north pole was chosen (a vertex or a surface point)."""
        return self.north is not None or self.north_point is not None

    @property
    def refine_preset(self) -> str:
        """Whose passes and steps refine the conformal map: the quality's, or at balance 1 ``fast``'s
        (its stretch-energy start replaces the angles a longer refinement would give)."""
        return "fast" if self.balance == 1 else self.quality

    @property
    def refine_passes(self) -> tuple[str, ...]:
        """The refinement passes this map runs, in order (keys of :data:`QUALITY_STEPS`)."""
        if self.method != "conformal":
            return ()
        area = self.normalize == "area" and not self.has_poles
        passes = [p for p in QUALITY_STEPS[self.refine_preset] if p != "area"]
        return (*passes, *(("area",) if area else ()))

    def check_mesh(self, n_vertices: int, n_faces: int) -> None:
        """Check the indices against a mesh's size.

        Raises
        ------
        OptionError
            Naming the option, its value and the valid range.
        """
        for name, size, what in (
            ("puncture", n_faces, "faces"),
            ("north", n_vertices, "vertices"),
            ("south", n_vertices, "vertices"),
            ("meridian", n_vertices, "vertices"),
        ):
            value = getattr(self, name)
            if value is not None and value >= size:
                label = "puncture face" if name == "puncture" else f"{name} vertex"
                raise OptionError(f"{label} {value} is out of range: the mesh has {size} {what} (0..{size - 1})")

    def replace(self, **changes: Any) -> MapOptions:
        """A copy with some options changed; defaults that depended on the changed ones are worked out again."""
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        values.update(changes)
        # the defaults that depend on the changed options: (dependent, what it depends on)
        for dependent, on in (
            ("normalize", {"method"}),
            ("quality", {"method"}),
            ("refine_iterations", {"method", "normalize", "north", "north_point", "quality", "balance"}),
        ):
            if on & set(changes) and dependent not in changes:
                values[dependent] = None
        return MapOptions(**values)

    def to_dict(self) -> dict[str, Any]:
        """The options as JSON-ready values."""
        d = dataclasses.asdict(self)
        if d["north_point"] is not None:
            d["north_point"] = list(d["north_point"])
        return d


def _whole(value: Any) -> bool:
    """Whether ``value`` is a whole number (an int, or a float without a fraction; not a bool or a string)."""
    try:
        return not isinstance(value, (bool, str)) and float(value).is_integer()
    except (TypeError, ValueError):
        return False


#: The options a command line sets, by field name, as argparse keywords (with the flag);
#: ``conformap map``, ``texture`` and ``render`` all build their map options from this.
CLI_FIELDS: dict[str, dict[str, Any]] = {
    "method": {
        "flag": "--method",
        "choices": METHODS,
        "help": "conformal: paper's map + flip repair + angle refinement (default); paper: the paper's map alone",
    },
    "normalize": {
        "flag": "--normalize",
        "choices": NORMALIZE,
        "help": "Moebius normalisation: least angle error (angle; default for --method conformal), half the area "
        "per hemisphere (median; default for --method paper) or least area distortion (area; with conformal, "
        "then a refinement with a small area term)",
    },
    "quality": {
        "flag": "--quality",
        "choices": QUALITIES,
        "help": "fast: a quick preview (a few refinement steps); balanced (the default): the map for most "
        "uses; best: the least angle error, for figures and measurements (about five times balanced's "
        "refinement); each polishes its worst corners (budgets: the documentation's tuning page)",
    },
    "refine_iterations": {
        "flag": "--refine-iterations",
        "type": int,
        "metavar": "N",
        "help": "most refinement steps in all, --method conformal only, instead of the --quality's "
        "(0 skips the refinement)",
    },
    "balance": {
        "flag": "--balance",
        "type": float,
        "metavar": "T",
        "help": "from conformal (0, the default) to area-preserving (1): the share of the conformal map's area "
        "distortion to remove, trading angle error for it; bijective at every value, the poles kept",
    },
    "solver": {
        "flag": "--solver",
        "choices": SOLVERS,
        "help": "linear solver: auto (default) is direct (CHOLMOD, else SuperLU), or amg (pyamg's multigrid) "
        "from 200,000 vertices where CHOLMOD is missing",
    },
    "puncture": {
        "flag": "--puncture",
        "type": int,
        "metavar": "FACE",
        "help": "the face the paper's map punctures (its stereographic pole: north with --method paper; "
        "the default map's gauge then moves it); default: one chosen from the mesh",
    },
    "north": {
        "flag": "--north",
        "type": int,
        "metavar": "V",
        "help": "vertex index that goes to the north pole (0, 0, 1)",
    },
    "north_point": {
        "flag": "--north-point",
        "type": float,
        "nargs": 3,
        "metavar": ("X", "Y", "Z"),
        "help": "a point on the surface for the north pole, instead of --north",
    },
    "south": {
        "flag": "--south",
        "type": int,
        "metavar": "V",
        "help": "vertex for the south pole (default: farthest from the north pole)",
    },
    "meridian": {
        "flag": "--meridian",
        "type": int,
        "metavar": "V",
        "help": "vertex put on longitude 0 (default: farthest from both poles)",
    },
}


def refine_schedule(options: MapOptions) -> dict[str, int]:
    """The most steps each refinement pass may take, summing to at most ``options.refine_iterations``.

    Each pass gets its share (its steps in :data:`QUALITY_STEPS`) of the budget, rounded down, the first
    pass what rounding leaves; a pass that stops early leaves its steps unused, so the total
    never exceeds the budget.

    Examples
    --------
    >>> refine_schedule(MapOptions())
    {'angle': 20, 'gauge': 10, 'mean-error': 20}
    >>> refine_schedule(MapOptions(refine_iterations=5))
    {'angle': 2, 'gauge': 1, 'mean-error': 2}
    """
    passes = options.refine_passes
    total = options.refine_iterations
    if not passes:
        return {}
    shares = QUALITY_STEPS[options.refine_preset]
    weight = sum(shares[p] for p in passes)
    caps = {p: total * shares[p] // weight for p in passes}
    caps[passes[0]] += total - sum(caps.values())
    return caps
