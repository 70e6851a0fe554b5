"""Stages one by one: puncture, solve, project, repair, refine; their Step records."""

import json

import numpy as np
import pytest

from _common import rotation
from conformap import SphereMapper, gallery
from conformap.cli._steps import step_line
from conformap.maps.stages import default_puncture, project_stage, puncture_rhs, refine_stage, repair_stage, solve_stage
from conformap.maps.steps import StepKind
from conformap.mesh.distortion import degree, flipped_faces


@pytest.fixture(scope="module")
def ctx():
    return SphereMapper(*gallery.bumpy_sphere(3)).context


def test_puncture_rhs_is_consistent():
    V, F = gallery.bumpy_sphere(2)
    a, b = puncture_rhs(V, F, 11)
    assert abs(a.sum()) < 1e-12 and abs(b.sum()) < 1e-12
    assert set(np.flatnonzero(a).tolist()) <= set(F[11].tolist()) and np.count_nonzero(b) == 3


def test_default_puncture_does_not_depend_on_rounding():
    # a symmetric mesh ties many faces; a moved copy must puncture the same one
    V, F = gallery.icosphere(3)
    f = default_puncture(V, F)
    for seed in range(4):
        assert default_puncture(V @ rotation(seed).T * 7.0 + 1.0, F) == f
    ring = np.flatnonzero(np.any(F == 5, axis=1))
    assert default_puncture(V, F, ring) in ring


def test_solve_then_project(ctx):
    face = default_puncture(ctx.V, ctx.F)
    z, info, step = solve_stage(ctx, face)
    assert len(info.residuals) == 2 and max(info.residuals) < 1e-10
    assert step.kind is StepKind.SOLVE and step_line(step.to_dict()) is None and step.detail["face"] == face
    S, zn, c, scale, projected = project_stage(ctx, z)
    assert degree(S, ctx.F) == pytest.approx(1.0, abs=1e-9)
    lit, _, _ = solve_stage(ctx, face, literal=True)
    assert degree(project_stage(ctx, lit)[0], ctx.F) == pytest.approx(-1.0, abs=1e-9)  # the paper's mirror
    np.testing.assert_allclose(zn, (z - c) / scale)
    assert projected.timing == "project"


def test_repair_and_refine_stages(ctx):
    face = default_puncture(ctx.V, ctx.F)
    S = project_stage(ctx, solve_stage(ctx, face)[0])[0]
    assert repair_stage(ctx, S) == (S, [])  # nothing folded: no step
    bad = S.copy()
    v = int(ctx.F[0, 0])
    bad[v] = -bad[v]  # fold the triangles around one vertex
    assert flipped_faces(bad, ctx.F).size
    skipped, steps = refine_stage(ctx, bad, 10)
    assert skipped is bad and steps[0].kind is StepKind.REFINEMENT_SKIPPED
    fixed, steps = repair_stage(ctx, bad)
    assert flipped_faces(fixed, ctx.F).size == 0
    assert steps[0].before["flipped"] > 0 and steps[0].after["flipped"] == 0
    T, (step,) = refine_stage(ctx, fixed, 5)
    assert step.iterations <= 5 and step.after["energy"] < step.before["energy"]
    json.dumps(step.to_dict())  # JSON-ready


def test_puncture_correction_removes_most_of_the_puncture_error(ctx):
    from conformap.maps.stages import HOLD_SHARE, correction_stage

    z, _, _ = solve_stage(ctx, default_puncture(ctx.V, ctx.F))
    S, *_ = project_stage(ctx, z)
    T, (step,) = correction_stage(ctx, S)
    assert (
        step.kind is StepKind.CORRECTION and step.kept and step_line(step.to_dict()).startswith("puncture correction: ")
    )
    # measured on bumpy_sphere(3): 2.00 -> 0.85 degrees mean
    assert step.after["angle_mean_deg"] < 0.6 * step.before["angle_mean_deg"]
    assert step.after["angle_mean_deg"] == pytest.approx(ctx.angle_mean(T))
    assert np.abs(np.linalg.norm(T, axis=1) - 1).max() < 1e-12
    # the held vertices, farthest from the puncture (the north pole), did not move
    held = np.argsort(S[:, 2], kind="stable")[: step.detail["held"]]
    assert step.detail["held"] == round(HOLD_SHARE * len(S))
    np.testing.assert_allclose(T[held], S[held], atol=1e-12)
    assert degree(T, ctx.F) == pytest.approx(1.0, abs=1e-9)


def test_puncture_correction_that_does_not_help_is_not_kept(ctx):
    from conformap.maps.stages import correction_stage

    # on a round sphere's exact map there is nothing to correct: kept only if the mean drops
    S, F = gallery.icosphere(3)
    mapper = SphereMapper(S, F)
    T, (step,) = correction_stage(mapper.context, S)
    assert not step.kept and T is S and step_line(step.to_dict()).endswith("; not kept")


def test_refinement_after_the_gauge_runs_only_where_the_gauge_moved_the_energy():
    # On a cube the gauge moves the chord triangles' angle energy by 95%: the angles are refined
    # again from the gauged map (0.04 deg mean after; 0.0425 without). On a bumpy sphere it moves
    # it by far less than GAUGE_REFINE_CHANGE, and the mean-error pass follows the gauge at once.
    from conformap.maps.stages import GAUGE_REFINE_CHANGE

    cube = (  # (../shared's cube.obj: a square prism of eight vertices, twelve outward triangles)
        np.array([[1, 0, 1], [0, 1, 1], [-1, 0, 1], [0, -1, 1],
                  [1, 0, -1], [0, 1, -1], [-1, 0, -1], [0, -1, -1]], float),
        np.array([[0, 1, 2], [7, 4, 0], [4, 5, 1], [5, 6, 2], [3, 2, 6], [6, 5, 4],
                  [2, 3, 0], [0, 3, 7], [1, 0, 4], [2, 1, 5], [6, 7, 3], [4, 7, 6]]),
    )  # fmt: skip
    for (V, F), runs in ((cube, True), (gallery.bumpy_sphere(3), False)):
        m = SphereMapper(V, F).map(quality="balanced")
        gauge = next(s for s in m.steps if s.kind is StepKind.ANGLE_GAUGE)
        change = abs(gauge.after["energy"] - gauge.before["energy"]) / gauge.before["energy"]
        assert (change > GAUGE_REFINE_CHANGE) == runs
        assert any(s.kind is StepKind.GAUGE_REFINEMENT for s in m.steps) == runs
        assert flipped_faces(m.S, F).size == 0


@pytest.mark.parametrize("seed, rounded", [(0, False), (1, True)])
def test_the_correction_holds_the_set_a_stable_sort_would(seed, rounded):
    # the held vertices by a partition: the same set as the first k of a stable argsort, ties
    # (rounded heights, all equal) going to the lowest indices as the sort puts them
    from conformap.maps.stages import _lowest

    z = np.random.default_rng(seed).normal(size=2000)
    z = np.round(z, 1) if rounded else z
    for k in (1, 7, 40, 1999):
        got = _lowest(z, k)
        assert len(got) == k and set(got.tolist()) == set(np.argsort(z, kind="stable")[:k].tolist())
    assert _lowest(np.zeros(9), 4).tolist() == [0, 1, 2, 3]
