"""The compiled kernels built ahead of time, once per machine, so that using them needs no numba.

numba's own cache (``njit(cache=True)``) still imports numba and builds its compiler's registries
in every process that loads the cached code: 0.75-0.85 s on 2 cores, a fifth of LaPy's whole map
of the 151k-vertex brain, spent by every ``conformap map`` of a large mesh. numba's ahead-of-time
compiler (``numba.pycc``) makes an extension module of the same kernels instead, which imports in
about a millisecond without numba. It is built once per machine and version (of the kernels'
source, this module, numba, llvmlite, numpy and Python), for the architecture's generic CPU (as
fast as the host's on the brain's angle loss), in a child process (:func:`build`), into
:func:`cache_dir`, and renamed into place whole; concurrent processes wait for one build (a lock
file). Where it cannot be built (no C compiler, no setuptools, a numba without pycc)
a marker file keeps later processes from trying again and numba's JIT-compiled kernels serve as
before. ``CONFORMAP_AOT=0`` turns the built module off.

The module's functions do not check their arguments: another dtype, a strided array or a
read-only one would be used as if it were of :data:`conformap._compiled.kernels.SIGNATURES`' types (wrong
numbers or a crash). So each is wrapped in a check that hands any other call to the JIT-compiled
kernel (``CONFORMAP_KERNELS_STRICT=1`` raises TypeError instead: the tests run so, to prove every
call fits).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

#: numba's handling of a division by zero in the kernels: IEEE's inf or nan, as numpy's, not a
#: test before every division that raises ZeroDivisionError (quicker, the same bits). A trial
#: point with a degenerate triangle is rejected by its caller (the line search's det > 0).
ERROR_MODEL = "numpy"
#: Seconds a build may take (about 15 on 2 cores).
BUILD_SECONDS = 600
_DTYPES = {"f8": np.float64, "i8": np.int64, "i4": np.int32, "u8": np.uint64, "b1": np.bool_}
_SCALARS = {
    "f8": (float, int, np.floating, np.integer),
    "i8": (int, np.integer),
    "b1": (bool, np.bool_),
}


def cache_dir() -> Path:
    """Where the built module lives: ``CONFORMAP_CACHE_DIR``, else the package's ``__pycache__``
    where it is writable (as numba's own cache), else the user's cache (``~/.cache/conformap``)."""
    given = os.environ.get("CONFORMAP_CACHE_DIR")
    if given:
        return Path(given)
    here = Path(__file__).resolve().parent / "__pycache__"
    if os.access(here if here.exists() else here.parent, os.W_OK):
        return here
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "conformap"


def module_name() -> str | None:
    """The built module's name, a digest of everything it depends on; None without numba."""
    numba, llvmlite = importlib.util.find_spec("numba"), importlib.util.find_spec("llvmlite")
    if numba is None or llvmlite is None or not numba.submodule_search_locations:
        return None
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    sources = (here / "kernels.py", here / "mesh_kernels.py", here / "aot.py")
    for path in (*sources, *(_version_file(s) for s in (numba, llvmlite))):
        h.update(path.read_bytes() if path.is_file() else str(path).encode())
    h.update(f"{np.__version__} {sys.version} {sysconfig.get_config_var('EXT_SUFFIX')} {platform.machine()}".encode())
    return "_conformap_kernels_" + h.hexdigest()[:16]


def _version_file(spec) -> Path:
    # (the package's generated version file: its bytes change with every release)
    return Path(next(iter(spec.submodule_search_locations))) / "_version.py"


def load(signatures: dict[str, str], jit: Callable[[str], Callable]) -> SimpleNamespace | None:
    """The built kernels, each guarded by its signature (``jit(name)`` takes other calls), building
    them first where they are missing; None where they cannot be had."""
    if os.environ.get("CONFORMAP_AOT", "1") == "0" or not sys.executable:
        return None
    name = module_name()
    if name is None:
        return None
    where = cache_dir()
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    path, failed = where / (name + suffix), where / (name + ".failed")
    if not path.exists():
        if failed.exists():
            return None
        try:
            where.mkdir(parents=True, exist_ok=True)
            with _lock(where / (name + ".lock")):
                if not path.exists() and not failed.exists():
                    _build_into(where, name, path, failed)
        except OSError:  # (no cache to write: the JIT's kernels)
            return None
        if not path.exists():
            return None
    try:
        loader = importlib.machinery.ExtensionFileLoader(name, str(path))
        spec = importlib.util.spec_from_file_location(name, path, loader=loader)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except ImportError:
        return None
    strict = os.environ.get("CONFORMAP_KERNELS_STRICT", "0") == "1"
    return SimpleNamespace(**{k: _guarded(k, getattr(module, k), sig, jit, strict) for k, sig in signatures.items()})


@contextlib.contextmanager
def _lock(path: Path):
    try:
        import fcntl
    except ImportError:  # (not POSIX: concurrent builds each rename a whole module into place)
        yield
        return
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _build_into(where: Path, name: str, path: Path, failed: Path) -> None:
    """Build the module in a child process into a temporary folder, then rename it to ``path``;
    on failure write ``failed`` (the child's last output) instead."""
    if sys.stderr is not None and sys.stderr.isatty():
        sys.stderr.write("conformap: compiling its kernels for this machine, once (about 15 s)\n")
        sys.stderr.flush()
    tmp = Path(tempfile.mkdtemp(prefix=name + ".", dir=where))
    try:
        # (this very package first on the child's path, whatever the working folder holds)
        root = str(Path(__file__).resolve().parents[2])
        code = (
            f"import sys; sys.path.insert(0, {root!r}); "
            "import conformap._compiled.kernels as k; k.build_module(*sys.argv[1:])"
        )
        cmd = [sys.executable, "-c", code, str(tmp), name]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=BUILD_SECONDS)
            built = [p for p in tmp.iterdir() if p.name.startswith(name)]
            error = None if run.returncode == 0 and len(built) == 1 else (run.stderr or run.stdout)[-2000:]
        except (OSError, subprocess.SubprocessError) as exc:
            error, built = f"{type(exc).__name__}: {exc}", []
        if error is None:
            os.replace(built[0], path)
        else:
            note = tmp / "failed"
            note.write_text(f"building the compiled kernels failed (numba's JIT serves instead):\n{error}\n")
            os.replace(note, failed)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _guarded(name: str, fast: Callable, signature: str, jit: Callable[[str], Callable], strict: bool) -> Callable:
    checks = _checks(signature)
    count = len(checks)
    # (the checks split by kind and looped over inline: a small mesh's map makes some 1000 calls,
    # each of up to 11 arguments; flags.carray is C-contiguous, aligned and writeable at once)
    arrays = [(i, what, ndim) for i, (kind, what, ndim) in enumerate(checks) if kind == "array"]
    scalars = [(i, what) for i, (kind, what, _) in enumerate(checks) if kind == "scalar"]
    ndarray = np.ndarray

    def kernel(*args: Any) -> Any:
        if len(args) == count:
            for i, dtype, ndim in arrays:
                a = args[i]
                if not (isinstance(a, ndarray) and a.dtype == dtype and a.ndim == ndim and a.flags.carray):
                    break
            else:
                for i, types in scalars:
                    if not isinstance(args[i], types):
                        break
                else:
                    return fast(*args)
        if strict:
            got = ", ".join(_describe(a) for a in args)
            raise TypeError(f"compiled kernel {name}{signature[signature.index('(') :]} called with ({got})")
        return jit(name)(*args)

    kernel.__name__ = kernel.__qualname__ = name
    kernel.__doc__ = fast.__doc__
    return kernel


def _checks(signature: str) -> list[tuple[str, Any, int]]:
    """``("array", dtype, ndim)`` or ``("scalar", types, 0)`` for each argument of a pycc signature."""
    inside = signature[signature.index("(") + 1 : signature.rindex(")")]
    out = []
    for code, dims in re.findall(r"(\w+)(\[[^\]]*\])?", inside):
        if dims:
            out.append(("array", np.dtype(_DTYPES[code]), dims.count(":") - dims.count("::")))
        else:
            out.append(("scalar", _SCALARS[code], 0))
    return out


def _describe(a: Any) -> str:
    if isinstance(a, np.ndarray):
        f = a.flags
        return f"{a.dtype}{list(a.shape)}{'' if f.c_contiguous else ' strided'}{'' if f.writeable else ' read-only'}"
    return type(a).__name__


def build(outdir: str, name: str, signatures: dict[str, str], functions) -> None:
    """Compile the kernels (``signatures``, each function an attribute of ``functions``) with numba.pycc
    into the module ``name`` in ``outdir`` (:func:`conformap._compiled.kernels.build_module` calls it)."""
    import warnings

    if module_name() != name:  # (another conformap's kernels would pass for these)
        raise SystemExit(f"conformap at {Path(__file__).parent} has other kernels than {name}")

    import numba.pycc.compiler as pycc_compiler
    from numba.core.compiler import Flags

    class _ReleaseGIL(Flags):  # (the threaded angle loss needs the GIL released, as njit(nogil=True))
        def __init__(self, *args, **kw):
            super().__init__(*args, **kw)
            self.release_gil = True
            self.error_model = ERROR_MODEL  # (as the JIT-compiled kernels: conformap._compiled.kernels._jit)

    pycc_compiler.Flags = _ReleaseGIL  # (in this child process only)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (pycc's pending deprecation)
        from numba.pycc import CC

        cc = CC(name)
        cc.output_dir = outdir
        cc.verbose = False
        for fname, sig in signatures.items():
            cc.export(fname, sig)(getattr(functions, fname))
        cc.compile()
