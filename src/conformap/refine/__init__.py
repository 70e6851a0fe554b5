"""Improve a bijective map to the sphere: repair flipped triangles, then lower the angle error.

The paper's harmonic map is conformal only in the limit of fine meshes: next to the
puncture, and wherever triangles are obtuse (negative cotangent weights), its
corner angles can be tens of degrees off, and a few triangles may fold over.
Two steps fix that, both working on the sphere positions directly:

* :func:`repair_flips` untangles folded triangles by re-solving a small patch
  around them with positive (clamped cotangent) weights, which by Tutte's theorem
  cannot fold, growing the patch until no triangle is flipped.
* :func:`refine_angles` then minimises the corner-angle error of the chord triangles,
  ``sum (theta' - theta)^2 (1 + (theta' - theta)^2 / tau^2)``, over the vertex
  positions on the unit sphere. Each step is preconditioned by a cotangent
  Laplacian scaled by the image size, and the line search refuses any step that
  would flip a triangle, so a bijective start stays bijective. The sign of each
  triangle along a step is a cubic in the step length (:func:`_orientation_cubic`),
  so infeasible trials cost no energy evaluation; when a near-degenerate triangle
  blocks a step, the step is also tried with that triangle's corners held still,
  which keeps input slivers from stalling the whole descent. ``loss`` replaces the
  squared error, e.g. by :func:`mean_error_loss` to lower the mean error itself.

:func:`trade_angle_for_area` goes the other way, from a bijective map towards equal areas by
Gauss-Newton steps on the angle and log-area errors together (the paper's 5.3);
:func:`stretch_to_area`'s stretch-energy steps move the areas towards the balance's first, which
the Gauss-Newton steps cannot do where the conformal map crowds.
"""

from conformap.refine.descent import RefineInfo, refine_angles
from conformap.refine.energies import angle_energy, log_area_energy, mean_error_loss
from conformap.refine.flips import RepairInfo, repair_flips
from conformap.refine.polish import PolishInfo, polish_worst
from conformap.refine.preconditioner import PreconditionerSlot
from conformap.refine.spaces import SPHERE, PatchSpace, SphereSpace
from conformap.refine.stretch import StretchInfo, stretch_to_area
from conformap.refine.tradeoff import TradeInfo, trade_angle_for_area

__all__ = [
    "PolishInfo",
    "RefineInfo",
    "RepairInfo",
    "polish_worst",
    "refine_angles",
    "repair_flips",
    "angle_energy",
    "mean_error_loss",
    "log_area_energy",
    "SphereSpace",
    "PatchSpace",
    "PreconditionerSlot",
    "SPHERE",
    "TradeInfo",
    "trade_angle_for_area",
    "StretchInfo",
    "stretch_to_area",
]
