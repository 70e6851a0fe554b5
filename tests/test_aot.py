"""The kernels built ahead of time (conformap._compiled.aot): guarded calls, the cache, and the same
maps as numba's JIT."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from conformap import gallery, sphere_map
from conformap._compiled import aot as _aot
from conformap._compiled import kernels as _kernels


def _numba_or_skip() -> None:
    if _aot.module_name() is None:
        pytest.skip("numba is not installed (the fast extra): nothing is built")


def _built_or_skip() -> None:
    """Skip where nothing could be built for want of a C compiler; fail where the build failed otherwise."""
    _numba_or_skip()
    if _aot.load(_kernels.SIGNATURES, _kernels._jit) is None:
        failed = _aot.cache_dir() / f"{_aot.module_name()}.failed"
        why = failed.read_text() if failed.exists() else "no module and no marker"
        if shutil.which("cc") is None and shutil.which("gcc") is None:
            pytest.skip(f"no C compiler: the kernels could not be built here ({why})")
        pytest.fail(f"the kernels were not built: {why}")


def _clear() -> None:
    _kernels._built.cache_clear()
    _kernels._compile.cache_clear()


def test_a_call_of_other_types_goes_to_the_jit_or_raises_when_strict():
    # the built functions read whatever they are given as their declared types: the guard lets
    # only those through (C-contiguous, writeable, the dtype and the dimensions) and no others
    fast = lambda *a: "built"  # noqa: E731
    jit = lambda name: lambda *a: f"jit {name}"  # noqa: E731
    axpy = _aot._guarded("axpy", fast, _kernels.SIGNATURES["axpy"], jit, strict=False)
    C = np.ones((10, 3))
    frozen = C.copy()
    frozen.flags.writeable = False
    assert axpy(2.0, C, C.copy()) == axpy(2, C, C) == axpy(np.float64(2), C, C) == "built"
    for args in [(2.0, C[::2], C[::2]), (2.0, C.astype(np.float32), C), (2.0, C.T, C), (2.0, C, frozen),
                 (2.0, C.ravel(), C), ("2", C, C), (2.0, C), (2.0, C.tolist(), C)]:  # fmt: skip
        assert axpy(*args) == "jit axpy"
    strict = _aot._guarded("axpy", fast, _kernels.SIGNATURES["axpy"], jit, strict=True)
    with pytest.raises(TypeError, match=r"axpy\(f8, f8\[:,::1\], f8\[:,::1\]\) called with \(float, float32\[10, 3\]"):
        strict(2.0, C.astype(np.float32), C)
    loss = _aot._guarded("angle_loss", fast, _kernels.SIGNATURES["angle_loss"], jit, strict=True)
    F, th, G, e = np.zeros((4, 3), dtype=np.int64), np.zeros((4, 3)), np.zeros((10, 3)), np.empty(4)
    assert loss(C, F, th, 0, 0.2, 0.0, 0.0, True, G, e, e.copy()) == "built"
    with pytest.raises(TypeError, match="int32"):
        loss(C, F.astype(np.int32), th, 0, 0.2, 0.0, 0.0, True, G, e, e.copy())


def test_every_signature_declares_each_argument_of_its_kernel():
    import inspect

    for name, signature in _kernels.SIGNATURES.items():
        params = inspect.signature(_kernels._function(name)).parameters
        assert len(_aot._checks(signature)) == len(params), name


def test_a_failed_build_is_remembered_and_numba_serves(tmp_path, monkeypatch):
    _numba_or_skip()
    monkeypatch.setenv("CONFORMAP_CACHE_DIR", str(tmp_path))
    runs = []

    def no_compiler(cmd, **kw):
        runs.append(cmd)
        return subprocess.CompletedProcess(cmd, 1, "", "error: command 'gcc' failed: No such file or directory")

    monkeypatch.setattr(_aot.subprocess, "run", no_compiler)
    assert _aot.load(_kernels.SIGNATURES, _kernels._jit) is None
    name = _aot.module_name()
    assert "gcc" in (tmp_path / f"{name}.failed").read_text() and len(runs) == 1
    assert _aot.load(_kernels.SIGNATURES, _kernels._jit) is None and len(runs) == 1  # (not tried again)
    assert [p.name for p in tmp_path.iterdir() if p.is_dir()] == []  # (its build folder removed)


def test_a_broken_module_in_the_cache_is_not_used(tmp_path, monkeypatch):
    _numba_or_skip()
    monkeypatch.setenv("CONFORMAP_CACHE_DIR", str(tmp_path))
    import sysconfig

    (tmp_path / (_aot.module_name() + sysconfig.get_config_var("EXT_SUFFIX"))).write_bytes(b"not a module")
    assert _aot.load(_kernels.SIGNATURES, _kernels._jit) is None


def test_a_cache_that_cannot_be_written_leaves_numbas_jit(tmp_path, monkeypatch):
    _numba_or_skip()
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("CONFORMAP_CACHE_DIR", str(tmp_path / "file" / "cache"))  # (a folder inside a file)
    assert _aot.load(_kernels.SIGNATURES, _kernels._jit) is None


def test_the_module_name_follows_the_versions(monkeypatch):
    _numba_or_skip()
    name = _aot.module_name()
    assert name == _aot.module_name() and name.startswith("_conformap_kernels_")
    monkeypatch.setattr(np, "__version__", np.__version__ + ".post1")
    assert _aot.module_name() != name


def test_a_large_mesh_is_mapped_without_importing_numba():
    # the built module needs no numba (0.75-0.85 s a process on 2 cores to import and set up)
    _built_or_skip()
    code = (
        "import sys, conformap; from conformap._compiled import kernels as _kernels; "
        "V, F = conformap.gallery.bumpy_sphere(6); "
        "assert len(F) >= _kernels.MIN_FACES; m = conformap.sphere_map(V, F, quality='fast'); "
        "print(m.distortion()['flipped'], 'numba' in sys.modules, _kernels.load().angle_loss.__module__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["0", "False", "conformap._compiled.aot"]


def test_the_built_kernels_map_as_numbas_jit(monkeypatch):
    # a map of 81,920 faces (checks, layout, Laplacian pattern, refinement: most kernels) with the
    # built module and with numba's JIT-compiled kernels: the same map to rounding
    _built_or_skip()
    V, F = gallery.bumpy_sphere(6)
    try:
        _clear()
        built = sphere_map(V, F, quality="fast")
        assert _kernels.load().axpy.__module__ == "conformap._compiled.aot"
        monkeypatch.setenv("CONFORMAP_AOT", "0")
        _clear()
        jit = sphere_map(V, F, quality="fast")
        assert _kernels.load().axpy.__module__ != "conformap._compiled.aot"
    finally:
        monkeypatch.undo()
        _clear()
    np.testing.assert_allclose(built.S, jit.S, rtol=0, atol=1e-9)
    assert built.distortion()["flipped"] == jit.distortion()["flipped"] == 0
