"""The package's layers, read from the source with ast: every import of a mrdesign module goes
down the order below (README.md, "Layout"), solvers/ and linalg/ are generic, no module takes
part in an import cycle, and no function is longer or takes more parameters than one person
reads at once."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mrdesign"

#: the layers, lowest first; a module imports only from its own layer or lower ones
ORDER = ["linalg", "spec", "plant", "lmi", "solvers", "methods", "checks", "design", "io",
         "top", "cli"]
#: top-level modules usable from every layer
ANYWHERE = {"mrdesign.errors", "mrdesign.settings", "mrdesign.version"}
#: the top-level modules above io and below cli (the library's entry points)
TOP = {"mrdesign.api", "mrdesign.batch", "mrdesign.cluster", "mrdesign.rates", "mrdesign.simulation", "mrdesign"}
#: what the generic layers may import besides ANYWHERE
GENERIC = {"linalg": {"linalg"}, "solvers": {"linalg", "solvers"}}

#: limits of one function: lines of its body (the signature and docstring not counted) and
#: parameters (self and cls not counted); a typer command's parameters are its options
MAX_LINES, MAX_PARAMS = 100, 10


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, ast.Module]:
    return {_module_name(p): ast.parse(p.read_text(), str(p)) for p in PACKAGE.rglob("*.py")}


def _imports(name: str, tree: ast.Module, known: set[str]) -> set[str]:
    """The mrdesign modules ``name`` imports, at module level or inside functions."""
    out = set()
    package = name if any(k.startswith(name + ".") for k in known) else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "mrdesign"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            if base.split(".")[0] != "mrdesign":
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.add(sub if sub in known else base)
    out.discard(name)
    return out


def _layer(module: str) -> str:
    parts = module.split(".")
    if module in TOP or len(parts) == 2 and parts[1] not in ORDER:
        return "top"
    return parts[1]


@pytest.fixture(scope="module")
def graph():
    mods = _modules()
    known = set(mods)
    return {m: _imports(m, t, known) for m, t in mods.items()}


def test_every_import_goes_down_the_layers(graph):
    wrong = []
    for m, deps in sorted(graph.items()):
        if m in ANYWHERE:
            assert not deps - ANYWHERE, f"{m} imports {deps - ANYWHERE}"
            continue
        mine = _layer(m)
        for d in sorted(deps - ANYWHERE):
            theirs = _layer(d)
            if ORDER.index(theirs) > ORDER.index(mine):
                wrong.append(f"{m} -> {d}")
            elif mine in GENERIC and theirs not in GENERIC[mine]:
                wrong.append(f"{m} -> {d} (a generic layer)")
    assert wrong == []


def test_no_import_cycle(graph):
    """No strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert cycles == []


def _body_lines(fn: ast.FunctionDef) -> int:
    body = fn.body
    if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)):
        body = body[1:]
    if not body:
        return 0
    return body[-1].end_lineno - body[0].lineno + 1


def _params(fn: ast.FunctionDef) -> int:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    return len([n for n in names if n not in ("self", "cls")])


def _is_command(fn: ast.FunctionDef, module: str) -> bool:
    """A typer command (registered on the app): its parameters are the command's options."""
    from mrdesign.cli import app

    return any(c.callback.__module__ == module and c.callback.__name__ == fn.name
               for c in app.registered_commands)


def test_no_function_is_too_long_or_takes_too_many_parameters():
    over = []
    for name, tree in sorted(_modules().items()):
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            lines, params = _body_lines(fn), _params(fn)
            if lines > MAX_LINES:
                over.append(f"{name}.{fn.name}: {lines} lines")
            if params > MAX_PARAMS and not _is_command(fn, name):
                over.append(f"{name}.{fn.name}: {params} parameters")
    assert over == []


def test_the_checks_above_see_what_they_check(graph):
    """The graph has every package's modules and their imports: a rule that read nothing
    would pass."""
    assert {_layer(m) for m in graph} >= set(ORDER) - {"methods"} | {"methods"}
    assert "mrdesign.methods.analysis" in graph["mrdesign.design.run"]
    assert "mrdesign.lmi.analysis" in graph["mrdesign.methods.analysis"]
    assert _params(ast.parse("def f(self, a, *b, c, **d): pass").body[0]) == 4
    assert _body_lines(ast.parse('def f():\n    "doc"\n    x = 1\n    y = 2\n').body[0]) == 2
