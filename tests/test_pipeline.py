"""The map as stages: typed step records, one budget, gauges that keep what they chose (issue 9's defects)."""

import numpy as np
import pytest

import conformap.maps.gauge as gauge_module
from _common import REFINED_ATOL
from conformap import MapOptions, SphereMapper, gallery, sphere_map
from conformap.cli._steps import FORMATS, step_line
from conformap.maps.gauge import south_share
from conformap.maps.steps import Step, StepKind
from conformap.mesh.geometry import face_areas


@pytest.mark.parametrize("method", ["paper", "conformal"])
def test_median_gauge_puts_half_the_area_in_each_hemisphere(method):
    # Before: the conformal method's last rotation undid the recentring (0.397 on this tooth).
    V, F = gallery.tooth(4)
    m = sphere_map(V, F, method=method, normalize="median")
    assert south_share(m.S, m.F, face_areas(V, m.F)) == pytest.approx(0.5, abs=0.01)
    assert m.distortion()["flipped"] == 0


def test_area_gauge_calls_area_normalization(monkeypatch):
    # Before: a plain Nelder-Mead from the identity, not the function the benchmark times.
    calls = []
    real = gauge_module.area_normalization

    def spy(*args, **kw):
        calls.append(kw)
        return real(*args, **kw)

    monkeypatch.setattr(gauge_module, "area_normalization", spy)
    V, F = gallery.bumpy_sphere(3)
    m = sphere_map(V, F, normalize="area", method="paper")
    (step,) = [s for s in m.steps if s.kind is StepKind.AREA_NORMALISATION]
    assert calls == [{}] and step.after["log_area_mean_abs"] <= step.before["log_area_mean_abs"]
    sphere_map(V, F, normalize="area", north=0)
    assert calls[-1] == {"fix_poles": True}


def test_solve_info_has_one_entry_per_right_hand_side():
    # Before: the geodesic solves for the poles appended to the map's record (four counts).
    V, F = gallery.tooth(3)
    mapper = SphereMapper(V, F, solver="cg")
    for _ in range(2):  # and a second map of the same mapper does not add to the first's
        m = mapper.map(north=0)
        assert len(m.solve.iterations) == len(m.solve.residuals) == 2
        assert min(m.solve.iterations) > 0 and max(m.solve.residuals) < 1e-10


@pytest.mark.parametrize("budget", [0, 1, 5, 12])
@pytest.mark.parametrize("normalize", ["angle", "area"])
def test_refine_iterations_bounds_every_refinement_step(budget, normalize):
    # Before: the budget bounded each pass (refine_iterations=5 gave 12 steps).
    V, F = gallery.bumpy_sphere(3)
    m = sphere_map(V, F, refine_iterations=budget, normalize=normalize)
    assert sum(s.iterations or 0 for s in m.steps) <= budget
    assert m.distortion()["flipped"] == 0


def test_steps_are_typed_records_with_report_lines():
    V, F = gallery.bumpy_sphere(3)
    m = sphere_map(V, F)
    kinds = [s.kind for s in m.steps]
    assert kinds[:2] == [StepKind.SOLVE, StepKind.PROJECT] and kinds[-1] is StepKind.ROTATION
    assert all(isinstance(s, Step) and s.seconds >= 0 for s in m.steps)
    ref = next(s for s in m.steps if s.kind is StepKind.ANGLE_REFINEMENT)
    assert ref.after["energy"] < ref.before["energy"] and ref.iterations > 0 and ref.stopped == "converged"
    assert str(ref) == f"angle refinement ({ref.seconds:.3g} s)"
    assert step_line(ref.to_dict()) == (
        f"angle refinement: {ref.iterations} steps, energy {ref.before['energy']:.4g} -> {ref.after['energy']:.4g} "
        "(converged)"
    )
    assert step_line(m.steps[0].to_dict()) is None  # the paper's own stages have none
    d = m.to_dict()["steps"]
    assert [s["name"] for s in d] == [k.value for k in kinds] and d[2]["iterations"] == m.steps[2].iterations
    # the stages' seconds add up to the timings
    assert m.timings["refine"] == pytest.approx(sum(s.seconds for s in m.steps if s.timing == "refine"))


def test_options_object_and_keywords_give_the_same_map():
    V, F = gallery.bumpy_sphere(2)
    mapper = SphereMapper(V, F)
    a = mapper.map(north=3, normalize="area")
    b = mapper.map(options=MapOptions(north=3, normalize="area"))
    np.testing.assert_allclose(a.S, b.S, atol=REFINED_ATOL)
    assert b.options.north == 3 and b.options.refine_iterations == 50


def test_options_must_match_the_mapper():
    from conformap import OptionError

    mapper = SphereMapper(*gallery.octahedron())
    with pytest.raises(OptionError, match="factorised with 'direct'"):
        mapper.map(options=MapOptions(solver="cg"))
    with pytest.raises(OptionError, match="not both"):
        mapper.map(options=MapOptions(), north=1)


@pytest.mark.parametrize("normalize", ["angle", "median", "area"])
def test_a_stage_can_be_swapped(normalize, monkeypatch):
    # the mapper's pipeline is a list of stages: dropping the refinements leaves the paper map + gauge
    V, F = gallery.bumpy_sphere(2)
    mapper = SphereMapper(V, F)
    full = mapper.map(normalize=normalize)
    from conformap.maps import stages

    improving = (stages.correction_stage, stages.repair_stage, stages.refine_stage, stages.angle_gauge_stage,
                 stages.mean_error_stage)  # fmt: skip
    real = mapper.pipeline
    monkeypatch.setattr(
        mapper,
        "pipeline",
        lambda opts, gauge, *density: [s for s in real(opts, gauge, *density) if s.run not in improving],
    )
    bare = mapper.map(normalize=normalize)
    dropped = {StepKind.CORRECTION, StepKind.FLIP_REPAIR, StepKind.ANGLE_REFINEMENT, StepKind.ANGLE_GAUGE}
    dropped |= {StepKind.MEAN_ERROR_REFINEMENT}
    assert not dropped & {s.kind for s in bare.steps} and dropped & {s.kind for s in full.steps}
    assert bare.distortion()["angle_mean"] > full.distortion()["angle_mean"]


def test_every_step_the_maps_record_has_its_report_line():
    # the stages record figures only; the CLI's formatters word every kind a map can record
    from conformap import disk_map

    V, F = gallery.bumpy_sphere(3)
    maps = [
        sphere_map(V, F),
        sphere_map(V, F, normalize="area"),
        sphere_map(V, F, normalize="median"),
        sphere_map(V, F, north=0, south=len(V) - 1),
        sphere_map(V, F, north=0, normalize="area"),
        sphere_map(V, F, north_point=[0.2, 0.3, 0.5] @ V[F[3]]),
    ]
    H, G = gallery.hemisphere(3)
    maps += [disk_map(H, G), disk_map(H, G, target="plane")]
    seen = set()
    for m in maps:
        for st in m.to_dict()["steps"]:
            kind = StepKind(st["name"])
            seen.add(kind)
            line = step_line(st)
            assert (line is None) == (kind not in FORMATS or not st["kept"] and kind is StepKind.ANGLE_GAUGE)
            assert line is None or line.startswith(kind.value.split()[0]) or kind is StepKind.ROTATION
    assert {StepKind.POLES, StepKind.AREA_DILATION, StepKind.ANGLE_DILATION, StepKind.AREA_REFINEMENT} <= seen
    assert {StepKind.AREA_NORMALISATION, StepKind.ROTATION, StepKind.DISK_START, StepKind.PLANE_START} <= seen
    assert set(FORMATS) | {StepKind.SOLVE, StepKind.PROJECT, StepKind.MEDIAN_NORMALISATION} == set(StepKind)
