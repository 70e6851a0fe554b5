"""The README's examples are executed, so they cannot rot; it stays a user's page."""

import re
import shlex

import pytest

from _common import ROOT, run_python_blocks
from conformap.cli import main

README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"```(\w+)\n(.*?)```", README, flags=re.S)


def test_readme_has_exactly_two_setup_commands_and_is_a_page():
    sh = [b for lang, b in BLOCKS if lang == "sh"]
    # the two set-up commands come first; the later sh block is examples (run below)
    assert sh[0].strip() == 'pip install ".[all]" && conformap demo -o demo'
    assert sh[1].strip() == 'pip install ".[test]" && python -m pytest'
    assert len(README.splitlines()) <= 200


def test_python_examples_run_on_the_core(workdir, capsys):
    code = [b for lang, b in BLOCKS if lang == "python"]
    assert code
    out = run_python_blocks(code, "README.md")
    assert out[0] == "True" and out[1] == "1.0 0"
    assert out[2].startswith("[0. 0. 1.]")
    assert out[3].startswith("surface has genus 1")
    assert out[4] == "0 True"
    assert (workdir / "spot_north.obj").exists()


def test_cli_examples_run_on_the_core(workdir, capsys):
    cmds = [ln[2:] for lang, b in BLOCKS if lang == "console" for ln in b.splitlines() if ln.startswith("$ ")]
    assert len(cmds) >= 3
    for cmd in cmds:
        argv = shlex.split(cmd)
        assert argv[0] == "conformap"
        assert main(argv[1:]) == 0, cmd
    capsys.readouterr()
    assert (workdir / "spot_sphere.obj").exists() and (workdir / "spot_disk.obj").exists()


@pytest.mark.needs("pyvista", "trimesh", "PIL", "matplotlib", "embreex")
def test_extras_examples_run(workdir, capsys):
    from conformap.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    cmds = [ln for lang, b in BLOCKS[2:] if lang == "sh" for ln in b.splitlines() if ln.startswith("conformap ")]
    assert any(c.startswith("conformap render") for c in cmds)
    for cmd in cmds:
        assert main(shlex.split(cmd)[1:]) == 0, cmd
    capsys.readouterr()
    assert (workdir / "spot_views.png").exists() and (workdir / "spot_flat.png").exists()
    assert (workdir / "spot_baked.glb").exists() and (workdir / "spot_baked.occlusion.png").exists()


def test_the_commands_listed_are_the_parsers():
    from conformap.cli import build_parser

    listed = re.findall(r"^\| `conformap (\w+)` \|", README, flags=re.M)
    parsers = build_parser()._subparsers._group_actions[0].choices
    assert sorted(listed) == sorted(parsers)


def test_the_timings_are_the_benchmarks_output():
    # every timing block of the README and the documentation is what benchmarks/readme_timings.py
    # rendered from its recorded figures (benchmarks/readme_timings.json), not typed in
    import importlib.util
    import json

    path = ROOT / "benchmarks" / "readme_timings.py"
    spec = importlib.util.spec_from_file_location("readme_timings", path)
    timings = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(timings)
    expected = timings.blocks(json.loads(timings.FIGURES.read_text()))
    found = {}
    for page in timings.PAGES:
        found.update(timings.page_blocks(page.read_text()))
    assert sorted(found) == sorted(expected)
    for name, text in expected.items():
        assert found[name] == text, name
