"""The package's imports read as the pipeline: no import circle, and no import from a lower stage to a higher one.

Every ``import`` / ``from ... import`` of a logcheck module anywhere in a file
(module level or inside a function: a lazy import that goes upward is still an
upward dependency) is read from the source with :mod:`ast`, so the test needs no
import side effects and sees modules that a run would not load.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "logcheck"

#: Stage of each top-level module or package: a module may import its own stage or a lower one.
#: ``flight`` is the data model (it imports nothing of ours but leaves); ``logs`` reads files into it.
STAGES = {
    0: ("errors", "_hashing", "_ranktest", "_jsonutil", "_atomic", "_textsafe", "_toml", "_versions", "_parallel", "_malloc",
        "vocabulary", "truth",
        "flight"),
    1: ("logs",),
    2: ("phases",),
    3: ("lyapunov",),
    4: ("model", "series"),
    5: ("sim", "sysid", "stability", "cache"),
    6: ("spectrum_log",),
    7: ("analysis",),
    8: ("compare",),
    9: ("report",),
    10: ("cli", "__main__"),
}
RANK = {name: stage for stage, names in STAGES.items() for name in names}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path):
    """``(target module, imported names, line, module level?)`` for every logcheck import in ``path``."""
    me = _module_name(path)
    pkg = me.split(".") if path.name == "__init__.py" else me.split(".")[:-1]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top_level = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "logcheck" or target.startswith("logcheck."):
                yield target, [a.name for a in node.names], node.lineno, id(node) in top_level
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("logcheck"):
                    yield a.name, [], node.lineno, id(node) in top_level


def _targets(target: str, names: list[str], modules: set[str]) -> list[str]:
    """The modules an import statement loads: ``from pkg import mod`` names the submodule."""
    subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
    return subs or [target]


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


SOURCES = sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)
MODULES = {_module_name(p) for p in SOURCES}


def test_every_module_has_a_stage():
    tops = {p.relative_to(PKG).parts[0].removesuffix(".py") for p in SOURCES} - {"__init__"}
    assert tops - set(RANK) == set(), "give the new module a stage in STAGES"


def test_no_import_goes_to_a_higher_stage():
    bad = []
    for path in SOURCES:
        me = _module_name(path)
        mine = _stage(me)
        if mine is None:  # the package root re-exports read_log lazily
            continue
        for target, names, line, _ in _imports(path):
            for t in _targets(target, names, MODULES):
                theirs = _stage(t)
                if theirs is None or theirs not in RANK:
                    continue
                if RANK[theirs] > RANK[mine]:
                    bad.append(f"{path.relative_to(PKG.parent)}:{line}: {me} (stage {RANK[mine]}) imports {t} "
                               f"(stage {RANK[theirs]})")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_flight_model_imports_only_leaves():
    leaves = set(STAGES[0])
    got = {_stage(t) for target, names, _, _ in _imports(PKG / "flight.py") for t in _targets(target, names, MODULES)}
    assert got <= leaves | {None}


def test_no_module_level_import_circle():
    graph: dict[str, set[str]] = {}
    for path in SOURCES:
        me = _module_name(path)
        deps = graph.setdefault(me, set())
        for target, names, _, top in _imports(path):
            if not top:
                continue
            for t in _targets(target, names, MODULES):
                while t not in MODULES and "." in t:  # "from pkg.mod import name" -> pkg.mod
                    t = t.rsplit(".", 1)[0]
                if t in MODULES and t != me:
                    deps.add(t)
    # A package's __init__ importing its own submodules is how packages work; a submodule importing
    # its package's __init__ back is the circle this looks for.
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cyc = trail[trail.index(nxt):] + [nxt] if nxt in trail else [node, nxt]
                if not all(c.startswith(nxt + ".") or c == nxt for c in cyc[1:-1]) or len(cyc) > 2:
                    cycles.append(" -> ".join(cyc))
            elif state.get(nxt) is None:
                visit(nxt, trail + [nxt])
        state[node] = 2

    for n in sorted(graph):
        if state.get(n) is None:
            visit(n, [n])
    assert not cycles, "module-level import circles:\n" + "\n".join(cycles)


def _string_imports_of_our_own(tree: ast.AST) -> list[str]:
    """``import_module(...)`` / ``__import__(...)`` calls whose module name is ours: a literal starting with
    ``logcheck`` or ``.``, or an f-string built on ``__name__`` / ``__package__``."""
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and node.args):
            continue
        fn = node.func
        name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", None)
        if name not in ("import_module", "__import__"):
            continue
        arg = node.args[0]
        ours = (isinstance(arg, ast.Constant) and isinstance(arg.value, str)
                and (arg.value.startswith("logcheck") or arg.value.startswith(".")))
        ours = ours or (isinstance(arg, ast.JoinedStr) and any(
            isinstance(n, ast.Name) and n.id in ("__name__", "__package__") for n in ast.walk(arg)))
        if ours:
            found.append(f"line {node.lineno}: {ast.unparse(node)}")
    return found


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PKG)))
def test_no_importlib_by_string_for_our_own_modules(path):
    """Our own modules are imported by import statements (which the checks above can see), never by name."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    assert not _string_imports_of_our_own(tree), _string_imports_of_our_own(tree)


def test_the_string_import_check_can_fail():
    bad = ast.parse('import importlib\nm = importlib.import_module(f"{__name__}.params")\n'
                    'n = __import__("logcheck.analysis")\nok = importlib.import_module(user_module)\n')
    assert len(_string_imports_of_our_own(bad)) == 2
