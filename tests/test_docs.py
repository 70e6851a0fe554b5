"""The documentation's examples are executed and its reference is held to the code."""

import re
import shlex

import pytest

from _common import ROOT, run_python_blocks
from conformap.cli import main

PYTHON_PAGE = (ROOT / "docs" / "python.md").read_text()
CLI_PAGE = (ROOT / "docs" / "cli.md").read_text()
#: The guide's blocks in reading order: the Python page, then the command line's.
BLOCKS = re.findall(r"```(\w+)\n(.*?)```", PYTHON_PAGE + CLI_PAGE, flags=re.S)


@pytest.mark.needs("meshio", "nibabel", "PIL", "trimesh")
def test_python_examples_run(workdir, capsys):
    code = [b for lang, b in BLOCKS if lang == "python"]
    assert code
    out = run_python_blocks(code, "docs/python.md")
    assert out[0] == "True" and out[1] == "1.0 0"
    assert out[3].startswith("surface has genus 1")
    assert out[4].startswith("[0. 0. 1.]")
    assert (workdir / "spot_sphere.ply").exists()
    from conformap import read_mesh
    from conformap.io.neuro import read_overlay

    sphere = read_mesh(workdir / "lh.sphere")
    assert sphere.format == "freesurfer" and abs(float((sphere.V**2).sum(axis=1).max()) ** 0.5 - 100) < 1e-3
    assert len(read_overlay(workdir / "lh.curv", len(sphere.V))) == len(sphere.V)
    flat = read_mesh(workdir / "lh.flat.obj")
    assert (flat.V[:, 2] == 0).all() and len(flat.V) >= len(sphere.V)


@pytest.mark.needs("meshio", "PIL")
@pytest.mark.needs("meshio", "PIL", "trimesh")
def test_cli_examples_run(workdir, capsys):
    cmds = [ln[2:] for lang, b in BLOCKS if lang == "console" for ln in b.splitlines() if ln.startswith("$ ")]
    assert len(cmds) >= 3
    for cmd in cmds:
        argv = shlex.split(cmd)
        assert argv[0] == "conformap"
        assert main(argv[1:]) == 0, cmd
    capsys.readouterr()
    assert (workdir / "spot_sphere.obj").exists() and (workdir / "spot_cg.ply").exists()


@pytest.mark.slow  # (the gallery: half a minute)
def test_rendering_examples_run(workdir, capsys):
    pytest.importorskip("pyvista", reason="rendering needs the render extra (pyvista)")
    from conformap.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    cmds = [ln for lang, b in BLOCKS if lang == "sh" for ln in b.splitlines() if ln.startswith("conformap ")]
    assert any(c.startswith("conformap render") for c in cmds) and any("gallery" in c for c in cmds)
    for cmd in cmds:
        argv = shlex.split(cmd)
        assert main(argv[1:]) == 0, cmd
    capsys.readouterr()
    assert (workdir / "spot_views.png").exists() and (workdir / "gallery" / "index.html").exists()
    index = (workdir / "gallery" / "index.html").read_text()
    views = sorted(p.name for p in (workdir / "gallery").glob("*.view.html"))
    assert len(views) == 9 and all(f'href="{v}"' in index for v in views)
    assert (workdir / "spot_flat.png").exists() and (workdir / "spot_flat.vertex_map.txt").exists()


def _subparsers():
    from conformap.cli import build_parser

    return build_parser()._subparsers._group_actions[0].choices


def test_synopses_match_the_parsers():
    from conformap.cli._options import ALIASES

    map_options = re.search(r"`MAP OPTIONS`, the same for .*?, are `([^`]*)`", CLI_PAGE, flags=re.S).group(1)
    synopses = dict(re.findall(r"^- `conformap (\w+) ([^`]*)`", CLI_PAGE, flags=re.M))
    parsers = _subparsers()
    assert set(synopses) == set(parsers)
    for name, text in synopses.items():
        text = text.replace("[MAP OPTIONS]", map_options).replace("[PROGRESS]", "[-v | -q] [--profile]")
        said = set(re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", text))
        actions = [a for a in parsers[name]._actions if a.option_strings]
        actions = [a for a in actions if "-h" not in a.option_strings]
        # (an old spelling is left out where it is one)
        flags = {f for a in actions for f in a.option_strings if ALIASES.get(f) != a.dest}
        missing = [a.option_strings for a in actions if not said & set(a.option_strings)]
        assert said <= flags and not missing, (
            f"conformap {name}: not in the parser {sorted(said - flags)}, not in docs/cli.md {missing}"
        )
        for a in actions:  # and the choices the page spells out are the parser's
            if a.choices:
                (listed,) = re.findall(re.escape(a.option_strings[0]) + r" ([\w|]+)", text)
                assert listed.split("|") == list(a.choices), (name, a.option_strings[0])
    assert "`--pole V` is the old spelling of `--north V`" in CLI_PAGE and ALIASES == {"--pole": "north"}


def test_checks_are_listed_in_the_order_they_run():
    from conformap.mesh.checks import CHECK_ORDER

    section = CLI_PAGE[CLI_PAGE.index("## What it checks") : CLI_PAGE.index("Inward-oriented input")]
    listed = [e for e in re.findall(r"`(?:conformap\.)?(\w+Error)`", section) if e not in ("MeshError", "ValueError")]
    assert listed == [e.__name__ for e in CHECK_ORDER]


@pytest.mark.slow  # (every example, the gallery too)
def test_every_example_runs_in_order_in_one_folder_and_none_overwrites_another(workdir, capsys):
    """The guide's examples as a reader runs them, top to bottom in one folder: each writes what it
    says (its -o files) and no example overwrites a file an earlier one wrote."""
    pytest.importorskip("pyvista", reason="rendering needs the render extra (pyvista)")
    from conformap.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    steps = []
    for lang, block in BLOCKS:
        if lang == "python":
            steps.append(("python", block))
        elif lang in ("console", "sh"):
            steps += [
                ("cli", ln.removeprefix("$ "))
                for ln in block.splitlines()
                if ln.removeprefix("$ ").startswith("conformap ")
            ]
    seen: dict = {}
    for kind, step in steps:
        if kind == "python":
            exec(compile(step, "docs/python.md", "exec"), {})
        else:
            argv = shlex.split(step)
            assert main(argv[1:]) == 0, step
            if "-o" in argv:
                assert (workdir / argv[argv.index("-o") + 1]).exists(), step
        for f in workdir.rglob("*"):
            if f.is_file() and "tests" not in f.parts:
                stamp = (f.stat().st_mtime_ns, f.stat().st_ino)
                before = seen.setdefault(f, (stamp, step))
                assert before[0] == stamp, f"{step!r} overwrote {f.name}, written by {before[1]!r}"
    capsys.readouterr()


def test_the_report_glosses_are_the_same_in_help_and_the_guide(capsys):
    from conformap.cli import build_parser
    from conformap.cli._report import GLOSSES

    for name, text in GLOSSES.items():
        assert f"- **{name}**: {text}." in CLI_PAGE, name
    with pytest.raises(SystemExit):
        build_parser().parse_args(["map", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert all(" ".join(text.split()) in out for text in GLOSSES.values())


def test_the_permissive_extra_is_all_but_the_gpl_one():
    import re

    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]

    def flat(name):  # (an extra's requirements with the extras it names expanded, by package name)
        out = set()
        for req in extras[name]:
            m = re.match(r"conformap\[(.*)\]", req)
            out |= set().union(*(flat(e) for e in m.group(1).split(","))) if m else {re.split(r"[<>=\[]", req)[0]}
        return out

    assert flat("permissive") == flat("all") - {"cvxopt"} and "cvxopt" in flat("all")
