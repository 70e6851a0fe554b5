"""Nothing lost: every output checked against every input before any work, a set of files written as one."""

import os
import re
import signal
import stat

import numpy as np
import pytest

from conformap import MeshWriteError, gallery, write_mesh
from conformap.cli import main
from conformap.io.outputs import OutputSet


def _files(folder):
    """Every file under ``folder`` (hidden ones too) with its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _two_spheres():
    V, F = gallery.icosphere(2)
    return np.vstack([V, V + [3.0, 0, 0]]), np.vstack([F, F + len(V)])


def test_map_of_all_pieces_refuses_a_piece_named_as_its_input(tmp_path, capsys):
    src = write_mesh(tmp_path / "res.part0.obj", *_two_spheres())
    before = _files(tmp_path)
    assert main(["map", str(src), "-o", str(tmp_path / "res.obj"), "--component", "all", "-q"]) == 2
    err = capsys.readouterr().err
    assert "refusing to overwrite the input" in err and err.count("\n") == 1
    assert _files(tmp_path) == before


@pytest.mark.needs("nibabel")
def test_distortion_overlays_never_overwrite_the_input(tmp_path, capsys):
    # FreeSurfer names have no suffix: an input called lh.areal is the prefix lh's areal overlay
    src = write_mesh(tmp_path / "lh.areal", *gallery.bumpy_sphere(2), format="freesurfer")
    before = _files(tmp_path)
    argv = ["map", str(src), "-o", str(tmp_path / "lh.sphere"), "--write-distortion", str(tmp_path / "lh")]
    assert main([*argv, "-q"]) == 2
    assert "refusing to overwrite the input" in capsys.readouterr().err
    assert _files(tmp_path) == before


def test_a_missing_overlay_folder_fails_before_any_work(tmp_path, capsys):
    src = write_mesh(tmp_path / "b.obj", *gallery.bumpy_sphere(2))
    argv = ["map", str(src), "-o", str(tmp_path / "s.obj"), "--write-distortion", str(tmp_path / "nodir" / "pre")]
    assert main([*argv, "-q"]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "validate" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.obj"]


@pytest.mark.needs("PIL")
def test_render_refuses_to_overwrite_its_image(tmp_path, capsys):
    from conformap.texture import grid_texture
    from conformap.texture.export import write_png

    src = write_mesh(tmp_path / "b.obj", *gallery.bumpy_sphere(2))
    image = write_png(tmp_path / "tex.png", grid_texture(32))
    before = image.read_bytes()
    assert main(["render", str(src), "-o", str(image), "--image", str(image)]) == 2
    assert "refusing to overwrite the input" in capsys.readouterr().err and image.read_bytes() == before


def test_a_read_only_output_is_refused_and_a_replaced_one_keeps_its_mode(tmp_path, capsys):
    src = write_mesh(tmp_path / "b.obj", *gallery.bumpy_sphere(2))
    locked = tmp_path / "locked.obj"
    locked.write_text("mine\n")
    locked.chmod(0o444)
    assert main(["map", str(src), "-o", str(locked), "-q"]) == 2
    assert "read-only" in capsys.readouterr().err and locked.read_text() == "mine\n"
    with pytest.raises(MeshWriteError, match="read-only"):
        write_mesh(locked, *gallery.bumpy_sphere(1))
    kept = tmp_path / "kept.obj"
    kept.write_text("old\n")
    kept.chmod(0o640)
    assert main(["map", str(src), "-o", str(kept), "-q"]) == 0
    assert stat.S_IMODE(kept.stat().st_mode) == 0o640 and kept.read_text() != "old\n"


def test_a_set_is_planned_once_per_path():
    out = OutputSet(["in.obj"])
    out.plan("a.obj")
    with pytest.raises(MeshWriteError, match="write it twice"):
        out.plan("./a.obj")
    with pytest.raises(MeshWriteError, match="refusing to overwrite the input"):
        out.plan("in.obj")


def _set_of_three(tmp_path, old: bool):
    names = ["a.obj", "a.mtl", "a.png"]
    if old:
        for n in names:
            (tmp_path / n).write_text(f"old {n}\n")
    out = OutputSet()
    for n in names:
        out.path(out.plan(tmp_path / n)).write_text(f"new {n}\n")
    return out, names


def test_a_failed_rename_restores_the_old_set(tmp_path, monkeypatch):
    out, names = _set_of_three(tmp_path, old=True)
    real, calls = os.replace, []

    def failing(a, b):
        calls.append(b)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(a, b)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(MeshWriteError, match="nothing written"):
        out.commit()
    monkeypatch.undo()
    assert _files(tmp_path) == {n: f"old {n}\n".encode() for n in names}  # (no staging folder left either)


def test_a_signal_during_the_commit_waits_for_it_and_says_what_was_written(tmp_path, monkeypatch):
    out, names = _set_of_three(tmp_path, old=True)
    real = os.replace

    def interrupted(a, b):
        signal.raise_signal(signal.SIGINT)  # (Ctrl-C as the first file is renamed)
        return real(a, b)

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt) as caught:
        out.commit()
    assert caught.value.written == [str(tmp_path / n) for n in names]
    assert _files(tmp_path) == {n: f"new {n}\n".encode() for n in names}


@pytest.mark.needs("nibabel")
def test_an_interrupted_command_names_what_it_wrote(tmp_path, monkeypatch, capsys):
    import conformap.io.outputs as outputs

    src = write_mesh(tmp_path / "b.obj", *gallery.bumpy_sphere(2))
    real = outputs.OutputSet._replace

    def then_ctrl_c(self, staged):
        signal.raise_signal(signal.SIGINT)
        return real(self, staged)

    monkeypatch.setattr(outputs.OutputSet, "_replace", then_ctrl_c)
    argv = ["map", str(src), "-o", str(tmp_path / "s.obj"), "--write-distortion", str(tmp_path / "s"), "-q"]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert "4 files written, complete:" in err and str(tmp_path / "s.curv") in err


def test_write_mesh_refuses_what_conformap_would_not_read_back(tmp_path):
    V, F = gallery.icosphere(1)
    cases = {
        "an (n, 3) array of numbers": (V[:, :2], F),
        "non-finite coordinates (first: [3])": (np.where(np.arange(len(V))[:, None] == 3, np.nan, V), F),
        "faces name vertices outside 0 to 41": (V, F + 100),
        "an (m, 3) array of integers": (V, F[:, :2]),
    }
    for message, (A, B) in cases.items():
        with pytest.raises(MeshWriteError, match=re.escape(message)):
            write_mesh(tmp_path / "w.obj", A, B)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
@pytest.mark.parametrize("command", [["check"], ["map", "--quality", "fast"]])
def test_a_report_to_a_full_device_is_one_line(command, tmp_path):
    import subprocess
    import sys

    from _common import DATA

    argv = [sys.executable, "-m", "conformap", command[0], str(DATA / "spot.obj"), *command[1:]]
    with open("/dev/full", "w") as full:
        run = subprocess.run(argv, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "No space left on device" in run.stderr


def test_quiet_prints_warnings_alone(tmp_path, capsys):
    # -q as in pip and git: no report, no progress; a warning still on stderr
    src = write_mesh(tmp_path / "h.obj", *gallery.hemisphere(3))
    assert main(["map", str(src), "-o", str(tmp_path / "s.obj"), "--target", "sphere", "--fill-holes", "-q"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("warning: the input was changed")


def test_a_file_name_too_long_is_one_line(tmp_path, capsys):
    assert main(["check", str(tmp_path / ("a" * 300 + ".obj"))]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "File name too long" in err
