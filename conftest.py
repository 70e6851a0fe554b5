"""Test configuration for tests/ and the doctests of src/: kernels held to their signatures, and
the `needs` marker that skips a test, naming its extra, where an optional module is missing."""

import os

# A call of the built kernels with other types than conformap._compiled.kernels.SIGNATURES raises instead of
# going quietly to numba's JIT: every call the tests make must fit (see conformap._compiled.aot).
os.environ.setdefault("CONFORMAP_KERNELS_STRICT", "1")

import importlib.util  # noqa: E402

import pytest  # noqa: E402

#: The extra that brings each optional module the tests may need (for the skip's reason).
EXTRA_OF = {
    "meshio": "io",
    "PIL": "texture",
    "trimesh": "texture",
    "matplotlib": "render",
    "pyvista": "render",
    "nibabel": "neuro",
    "pyamg": "amg",
    "dask": "batch",
    "numba": "fast",
    "embreex": "bake",
}

#: The doctests of src that need an extra, by item name.
DOCTEST_NEEDS = {
    "conformap.texture.export.export_textured": ("PIL", "trimesh", "matplotlib"),
    "conformap.io.neuro": ("nibabel",),
    "conformap.linalg.iterative.MultigridPreconditioner": ("pyamg",),
}


def pytest_configure(config):
    config.addinivalue_line("markers", "needs(*modules): skipped, with the extra named, where a module is missing")


def pytest_collection_modifyitems(config, items):
    for item in items:
        needs = DOCTEST_NEEDS.get(item.name)
        if needs:
            item.add_marker(pytest.mark.needs(*needs))


def pytest_runtest_setup(item):
    for mark in item.iter_markers("needs"):
        missing = [m for m in mark.args if importlib.util.find_spec(m) is None]
        if missing:
            extras = sorted({EXTRA_OF[m] for m in missing})
            pytest.skip(f"needs {', '.join(missing)}, not installed (pip install 'conformap[{','.join(extras)}]')")


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A fresh folder holding a copy of tests/data, as the working folder: where a page's examples run."""
    import shutil
    from pathlib import Path

    shutil.copytree(Path(__file__).parent / "tests" / "data", tmp_path / "tests" / "data")
    monkeypatch.chdir(tmp_path)
    return tmp_path
