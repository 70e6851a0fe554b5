"""MapOptions: every rule between options in one place, and the command lines built from it."""

import dataclasses

import pytest

from conformap import OptionError, gallery, sphere_map
from conformap.cli import build_parser
from conformap.maps.options import CLI_FIELDS, MapOptions, refine_schedule


def test_defaults_depend_on_the_method():
    assert MapOptions().normalize == "angle" and MapOptions(method="paper").normalize == "median"
    assert MapOptions().refine_iterations == 50 and MapOptions(normalize="area").refine_iterations == 70
    assert MapOptions(normalize="area", north=0).refine_iterations == 50  # no area refinement with poles
    assert MapOptions(method="paper").refine_iterations == 0
    assert MapOptions().quality == "balanced" and MapOptions(method="paper").quality is None


def test_quality_sets_the_budget_unless_one_is_given():
    budgets = {q: (MapOptions(quality=q).refine_iterations, MapOptions(quality=q, normalize="area").refine_iterations)
               for q in ("fast", "balanced", "best")}  # fmt: skip
    assert budgets == {"fast": (4, 19), "balanced": (50, 70), "best": (250, 350)}
    assert refine_schedule(MapOptions(quality="fast")) == {"angle": 4}
    # best gives its extra steps to the mean-error pass (a long first pass stalls what follows)
    assert refine_schedule(MapOptions(quality="best")) == {"angle": 20, "gauge": 10, "mean-error": 220}
    assert MapOptions(quality="best", refine_iterations=7).refine_iterations == 7
    # a changed gauge redoes the budget but keeps the preset
    o = MapOptions(quality="fast").replace(normalize="area")
    assert o.quality == "fast" and o.refine_iterations == 19


def test_balance_1_refines_its_start_as_fast_does_unless_a_budget_is_given():
    # (its stretch-energy steps replace the start's angles: a longer refinement would be lost)
    for q in ("fast", "balanced", "best"):
        o = MapOptions(quality=q, balance=1)
        assert o.quality == q and o.refine_preset == "fast" and refine_schedule(o) == {"angle": 4}
    assert MapOptions(balance=0.5).refine_preset == "balanced" and MapOptions(balance=0.5).refine_iterations == 50
    o = MapOptions(balance=1, refine_iterations=30)
    assert o.refine_iterations == 30 and refine_schedule(o) == {"angle": 30}
    assert o.replace(balance=0).refine_iterations == 50 and MapOptions().refine_preset == "balanced"


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"method": "magic"}, "unknown method 'magic'"),
        ({"normalize": "volume"}, "unknown normalize 'volume'"),
        ({"solver": "lu"}, "unknown solver 'lu'"),
        ({"south": 3}, "need a north pole"),
        ({"meridian": 3}, "need a north pole"),
        ({"north": 1, "north_point": (0, 0, 1)}, "not both"),
        ({"north": 3, "south": 3}, "three different vertices"),
        ({"north_point": (0, float("nan"), 1)}, "three finite numbers"),
        ({"north_point": (0, 1)}, "three finite numbers"),
        ({"refine_iterations": -1}, "refine_iterations must be an integer >= 0"),
        ({"refine_iterations": 2.5}, "refine_iterations must be an integer >= 0"),
        ({"method": "paper", "refine_iterations": 10}, "budget of the conformal method"),
        ({"method": "paper", "quality": "fast"}, "preset of the conformal method"),
        ({"quality": "ultra"}, "unknown quality 'ultra'; choose one of fast, balanced, best"),
        ({"literal_orientation": True}, "only for method='paper'"),
        ({"puncture": -1}, "puncture must be >= 0"),
        ({"north": 1.5}, "north must be an index"),
        ({"south": "far", "north": 0}, "south must be an index"),
        ({"puncture": [1, 2]}, "puncture must be an index"),
    ],
)
def test_bad_options_are_option_errors(kw, match):
    with pytest.raises(OptionError, match=match):
        MapOptions(**kw)


def test_option_errors_are_value_errors_and_conformap_errors():
    import conformap

    assert issubclass(OptionError, ValueError) and issubclass(OptionError, conformap.ConformapError)


def test_indices_are_checked_against_the_mesh():
    V, F = gallery.octahedron()
    with pytest.raises(OptionError, match="puncture face 8 is out of range: the mesh has 8 faces"):
        sphere_map(V, F, puncture=8)
    with pytest.raises(OptionError, match="meridian vertex 6 is out of range: the mesh has 6 vertices"):
        sphere_map(V, F, north=0, meridian=6)


def test_options_are_frozen_and_replace_redoes_the_defaults():
    o = MapOptions(method="paper")
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.method = "conformal"
    c = o.replace(method="conformal")
    assert c.normalize == "angle" and c.quality == "balanced" and c.refine_iterations == 50
    assert MapOptions(normalize="area").replace(north=2).refine_iterations == 50
    assert c.replace(method="paper").quality is None


def test_budget_is_shared_by_the_passes():
    for total in (0, 1, 5, 37, 250):
        caps = refine_schedule(MapOptions(refine_iterations=total))
        assert sum(caps.values()) == total and min(caps.values()) >= 0
    assert refine_schedule(MapOptions(normalize="area")) == {"angle": 20, "gauge": 10, "mean-error": 20, "area": 20}


def test_every_cli_field_is_an_option_and_every_option_but_one_has_a_flag():
    names = {f.name for f in dataclasses.fields(MapOptions)}
    assert set(CLI_FIELDS) == names - {"literal_orientation"}
    for name, spec in CLI_FIELDS.items():
        assert spec["flag"] == "--" + name.replace("_", "-") and spec["help"]


#: One value for every map option, as a user would type it.
EVERY_OPTION = [
    "--method", "conformal", "--normalize", "area", "--refine-iterations", "7", "--solver", "cg",
    "--puncture", "4", "--north-point", "0.1", "0.2", "0.9", "--south", "2", "--meridian", "5",
]  # fmt: skip


@pytest.mark.parametrize("command", ["map", "texture", "render"])
def test_map_texture_and_render_take_the_same_map_options(command):
    from conformap.cli._options import job_from_args
    from conformap.job import SurfaceJob, map_options

    parser = build_parser()
    out = {"map": [], "texture": ["-o", "x.glb"], "render": ["-o", "x.png"]}[command]
    args = parser.parse_args([command, "in.obj", *out, *EVERY_OPTION])
    opts = map_options(job_from_args(SurfaceJob, args))
    assert opts == MapOptions(
        method="conformal", normalize="area", refine_iterations=7, solver="cg", puncture=4,
        north_point=(0.1, 0.2, 0.9), south=2, meridian=5,
    )  # fmt: skip
    # the old spelling of --north is still taken, and the same as --north
    assert (
        map_options(job_from_args(SurfaceJob, parser.parse_args([command, "in.obj", *out, "--pole", "3"]))).north == 3
    )
    choices = {a.dest: a.choices for a in parser._subparsers._group_actions[0].choices[command]._actions}
    for name, spec in CLI_FIELDS.items():
        assert choices[name] == spec.get("choices")


@pytest.mark.parametrize("command", ["texture", "render"])
def test_texture_and_render_default_the_north_pole_to_the_highest_vertex(command):
    from conformap.cli._options import job_from_args
    from conformap.job import SurfaceJob, map_options

    parser = build_parser()
    out = {"texture": "x.glb", "render": "x.png"}[command]
    job = job_from_args(SurfaceJob, parser.parse_args([command, "in.obj", "-o", out]))
    opts = map_options(job, pole_default=lambda: {"north": 7, "meridian": 3})
    assert (opts.north, opts.meridian) == (7, 3)
    args = parser.parse_args([command, "in.obj", "-o", out, "--north-point", "0", "0", "1"])
    assert map_options(job_from_args(SurfaceJob, args), pole_default=lambda: {"north": 7}).north is None
    args = parser.parse_args([command, "in.obj", "-o", out, "--north", "2"])  # (a pole given: none defaulted)
    opts = map_options(job_from_args(SurfaceJob, args), pole_default=lambda: {"north": 7, "meridian": 3})
    assert (opts.north, opts.meridian) == (2, None)


def test_a_north_point_off_the_surface_is_an_error_naming_it():
    from conformap import OptionError, gallery, sphere_map

    V, F = gallery.bumpy_sphere(2)
    for far in ([1e9, 0, 0], [0, 0, 1e308], [0, 0, 1.5]):  # (the last: half a radius above the top)
        with pytest.raises(OptionError, match="north point .* off the surface|from the surface"):
            sphere_map(V, F, north_point=far)
    near = V[F[5]].mean(axis=0) * 1.001  # (a point read from a viewer: a little off its triangle)
    assert sphere_map(V, F, north_point=near).north_point[0] == 5
