"""The README's examples are executed, so they cannot rot."""

import re
import shlex
import shutil

import pytest

from _common import DATA, ROOT
from conformap.cli import main

README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"```(\w+)\n(.*?)```", README, flags=re.S)


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    shutil.copytree(DATA, tmp_path / "tests" / "data")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_readme_has_exactly_two_setup_commands():
    sh = [b for lang, b in BLOCKS if lang == "sh"]
    # the two set-up commands come first; later sh blocks are examples (run below)
    assert sh[0].strip() == 'pip install ".[all]" && conformap demo -o demo'
    assert sh[1].strip() == 'pip install ".[test]" && python -m pytest'


def test_python_examples_run(workdir, capsys):
    code = [b for lang, b in BLOCKS if lang == "python"]
    assert code
    for block in code:
        exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "True" and out[1] == "1.0 0"
    assert out[3].startswith("surface has genus 1")
    assert out[4].startswith("[0. 0. 1.]")
    assert (workdir / "spot_sphere.ply").exists()


def test_cli_examples_run(workdir, capsys):
    cmds = [ln[2:] for lang, b in BLOCKS if lang == "console" for ln in b.splitlines() if ln.startswith("$ ")]
    assert len(cmds) >= 3
    for cmd in cmds:
        argv = shlex.split(cmd)
        assert argv[0] == "conformap"
        assert main(argv[1:]) == 0, cmd
    capsys.readouterr()
    assert (workdir / "spot_sphere.obj").exists() and (workdir / "spot_sphere.ply").exists()


def test_rendering_examples_run(workdir, capsys):
    pytest.importorskip("pyvista", reason="rendering needs the render extra (pyvista)")
    from conformap.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(why)
    cmds = [ln for lang, b in BLOCKS[2:] if lang == "sh" for ln in b.splitlines() if ln.startswith("conformap ")]
    assert any(c.startswith("conformap render") for c in cmds) and any("gallery" in c for c in cmds)
    for cmd in cmds:
        argv = shlex.split(cmd)
        assert main(argv[1:]) == 0, cmd
    capsys.readouterr()
    assert (workdir / "spot.png").exists() and (workdir / "gallery" / "index.html").exists()
