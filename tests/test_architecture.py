"""The folders are the architecture: no import circle, and no arrow from a lower layer to a higher one."""

import ast
from pathlib import Path

import conformap

SRC = Path(conformap.__file__).parent

#: Each top-level part of the package and its layer: a module may import from its own layer and
#: those below it, never from above (function-level imports included).
LAYERS = {
    "_exceptions": 0, "_optional": 0, "_numeric": 0, "_tol": 0, "_compiled": 0, "backend": 0, "_ranges": 0,
    "mesh": 1, "io": 1, "gallery": 1,
    "linalg": 2,
    "refine": 3,
    "maps": 4,
    "texture": 5,
    "render": 6, "view": 6,
    "job": 7,
    "batch": 8,
    "cli": 9, "__main__": 9,
}  # fmt: skip


def _modules() -> dict[str, Path]:
    out = {}
    for p in SRC.rglob("*.py"):
        parts = p.relative_to(SRC).with_suffix("").parts
        name = ".".join(("conformap", *parts)).removesuffix(".__init__")
        out[name] = p
    return out


def _imports(path: Path, name: str, modules: dict) -> set[str]:
    """Every conformap module ``path`` imports, at module level or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                full = f"{node.module}.{a.name}"
                found.add(full if full in modules else node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {m for m in found if m in modules and m != name}


def test_the_package_uses_absolute_imports_only():
    relative = [
        p.name
        for p in SRC.rglob("*.py")
        if any(isinstance(n, ast.ImportFrom) and n.level for n in ast.walk(ast.parse(p.read_text())))
    ]
    assert not relative


def test_no_arrow_runs_up_a_layer():
    modules = _modules()
    up = []
    for name, path in modules.items():
        part = name.split(".")[1] if name != "conformap" else None
        if part is None:
            continue  # (the package's own __init__ names the public API lazily)
        for target in _imports(path, name, modules):
            tpart = target.split(".")[1] if target != "conformap" else "conformap"
            if tpart != "conformap" and LAYERS[tpart] > LAYERS[part]:
                up.append(f"{name} -> {target}")
    assert not up, up


def test_no_import_circle():
    modules = _modules()
    graph = {n: _imports(p, n, modules) - {"conformap"} for n, p in modules.items()}
    index, low, stack, on, circles, counter = {}, {}, [], set(), [], [0]

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                circles.append(sorted(part))

    for v in graph:
        if v not in index:
            visit(v)
    assert not circles, circles


def test_no_library_module_imports_the_command_line():
    modules = _modules()
    bad = [n for n, p in modules.items() if ".cli" not in n and n.split(".")[-1] != "__main__"]
    bad = [n for n in bad if any(t.startswith("conformap.cli") for t in _imports(modules[n], n, modules))]
    assert not bad, bad


def _code_lines(node: ast.AST, lines: list[str]) -> int:
    """Lines of code of a function: its body's lines, docstrings, blank lines and comments aside."""
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]  # (the docstring)
    if not body:
        return 0
    span = lines[body[0].lineno - 1 : node.end_lineno]
    return sum(1 for line in span if line.strip() and not line.strip().startswith("#"))


def test_modules_and_functions_stay_readable_in_size():
    # at most 600 lines a module and 60 lines of code a function (docstrings aside)
    long_modules, long_functions = [], []
    for path in SRC.rglob("*.py"):
        text = path.read_text()
        lines = text.splitlines()
        if len(lines) > 600:
            long_modules.append((path.name, len(lines)))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and _code_lines(node, lines) > 60:
                long_functions.append((path.name, node.name, _code_lines(node, lines)))
    assert not long_modules and not long_functions
