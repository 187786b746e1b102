"""The package's import graph: data flows one way, records and the loader -> plant ->
reduction -> synthesis -> verification -> the orchestrator (flexctl.pipeline) -> export
(the code and bundle generators) -> report, sweeps, tuning, CLI and the public API.

Every ``import`` and ``from ... import`` statement of every module is read with ``ast``
(at the top, inside functions and under ``TYPE_CHECKING`` alike) and resolved to the
flexctl module it names; a name imported from a package that exports it lazily
(:mod:`flexctl._lazy`) resolves to the submodule the package's export table names, and the
command line's table of subcommand modules counts as imports of them.  Every module of the
package has a layer, so no edge goes unchecked.

A second reading takes only what runs when a module is imported (its top level, not its functions,
not ``TYPE_CHECKING``): what a subcommand's ``--help`` loads imports nothing but the standard library.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "flexctl"

#: the layers, upstream first: a module may import its own layer and the ones before it.
#: An entry names a module and everything below it; the package ``flexctl`` itself only
#: its ``__init__``, whose lazy public names come from every layer (so it is the last).
LAYERS = (
    # helpers that import no other flexctl module
    ("flexctl.exceptions", "flexctl._blas", "flexctl._figures", "flexctl._interrupt", "flexctl._json",
     "flexctl._lazy", "flexctl._progress", "flexctl._versions"),
    # records, validation and the design-file loader
    ("flexctl._validate", "flexctl.params", "flexctl.settings", "flexctl.spec", "flexctl.variation",
     "flexctl.uncertainty", "flexctl.design"),
    ("flexctl.plant", "flexctl.lti", "flexctl.dynamics"),
    ("flexctl.reduction",),
    ("flexctl.synthesis",),
    ("flexctl.verification",),
    ("flexctl.pipeline",),
    # the export bundle and code generators: the report links what they write, never the reverse
    ("flexctl.export",),
    ("flexctl.report", "flexctl.sweep", "flexctl.tune", "flexctl.cli", "flexctl.api",
     "flexctl.results", "flexctl.__main__", "flexctl"),
)

#: the loader and the records it produces (a loaded design is these modules' work alone)
LOADER = ("flexctl.design", "flexctl.spec", "flexctl.settings", "flexctl.uncertainty", "flexctl.variation",
          "flexctl.params", "flexctl._validate")

#: the numerical packages: they take models as arguments
NUMERICAL = ("flexctl.plant", "flexctl.lti", "flexctl.dynamics", "flexctl.reduction", "flexctl.synthesis",
             "flexctl.verification")

#: the only imports by a string in the package, each with the reason it is one and how this
#: test still sees what it imports
STRING_IMPORTS = {
    "_lazy.py": "the lazy exports of package __init__ files (PEP 562); each package's export table "
                "is read here as imports of the submodules it names",
    "cli/__init__.py": "a subcommand's module is loaded when that subcommand runs, so --help loads none; "
                       "its COMMANDS table is read here as imports of those modules",
    "cli/sweep.py": "--evaluate MODULE:FUNCTION loads a module the user names, not one of the package",
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _package_of(path: Path) -> list[str]:
    name = module_name(path)
    return name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]


def _relative(package: list[str], level: int, rest: str | None) -> str:
    base = package[:len(package) - (level - 1)]
    return ".".join(base + ([rest] if rest else []))


def imported_names(path: Path) -> set[str]:
    """The flexctl modules and names in them that ``path`` imports anywhere in its text."""
    package = _package_of(path)
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            target = _relative(package, node.level, node.module) if node.level else node.module or ""
            found.add(target)
            found.update(f"{target}.{a.name}" for a in node.names)
    return {m for m in found if m == "flexctl" or m.startswith("flexctl.")}


def lazy_export_table(path: Path) -> dict[str, str]:
    """Name -> absolute module of a package's ``lazy_exports(__name__, TABLE)`` (empty without one)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    tables = {t.id: node.value for node in tree.body if isinstance(node, ast.Assign)
              for t in node.targets if isinstance(t, ast.Name)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "lazy_exports":
            arg = node.args[1]
            expr = tables[arg.id] if isinstance(arg, ast.Name) else arg
            table = eval(compile(ast.Expression(expr), str(path), "eval"), {"__builtins__": {}, "dict": dict})
            out = {}
            for name, sub in table.items():
                rel = "." + sub
                level = len(rel) - len(rel.lstrip("."))
                out[name] = _relative(_package_of(path), level, rel.lstrip("."))
            return out
    return {}


def command_modules(path: Path) -> set[str]:
    """The subcommand modules of the command line's ``COMMANDS`` table."""
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.AnnAssign) and getattr(node.target, "id", "") == "COMMANDS":
            return {module for module, _ in ast.literal_eval(node.value).values()}
    raise AssertionError(f"{path}: no COMMANDS table")


def dynamic_imports(path: Path) -> list[str]:
    """Imports by a string in ``path``: ``importlib`` itself, ``import_module``, ``__import__``
    (``importlib.metadata``, which reads package versions, is not one)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import) and any(a.name == "importlib" for a in node.names):
            out.append(f"line {node.lineno}: import importlib")
        elif isinstance(node, ast.ImportFrom) and node.module == "importlib" and \
                any(a.name in ("import_module", "__import__") for a in node.names):
            out.append(f"line {node.lineno}: from importlib import import_module")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "__import__":
            out.append(f"line {node.lineno}: __import__(...)")
        elif isinstance(node, ast.Attribute) and node.attr == "import_module":
            out.append(f"line {node.lineno}: .import_module")
    return out


FILES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
LAZY = {m: t for m, p in FILES.items() if p.name == "__init__.py" and (t := lazy_export_table(p))}


def resolve(name: str) -> str:
    """The module an imported name stands for: the module itself, the module a name is
    defined in, or (for a lazily exported name) the submodule the package loads it from."""
    while name not in FILES:
        owner, _, attr = name.rpartition(".")
        if owner in LAZY and attr in LAZY[owner]:
            return resolve(LAZY[owner][attr])
        name = owner
    return name


def _edges(module: str) -> set[str]:
    names = set(imported_names(FILES[module])) | set(LAZY.get(module, {}).values())
    if module == "flexctl.cli":
        names |= command_modules(FILES[module])
    return {resolve(n) for n in names} - {module}


GRAPH = {m: _edges(m) for m in FILES}


def _within(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or (p != "flexctl" and module.startswith(p + ".")) for p in prefixes)


def layer(module: str) -> int | None:
    return next((i for i, prefixes in enumerate(LAYERS) if _within(module, prefixes)), None)


def importers_of(targets: tuple[str, ...], among: tuple[str, ...]) -> list[str]:
    return sorted(f"{m} -> {d}" for m, deps in GRAPH.items() if _within(m, among)
                  for d in deps if _within(d, targets))


def reachable(start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(GRAPH[m])
    return seen


def test_the_reader_resolves_every_kind_of_import():
    """The graph is not empty by accident: edges known to exist are found."""
    assert "flexctl.pipeline" in GRAPH["flexctl.report.stages"]                 # from ..pipeline import
    assert "flexctl.synthesis.hinf" in GRAPH["flexctl.pipeline"]                 # inside a function
    assert "flexctl.verification.harness" in GRAPH["flexctl.pipeline"]           # under TYPE_CHECKING
    assert "flexctl.plant.modal" in GRAPH["flexctl.verification.harness"]
    assert "flexctl.spec" in GRAPH["flexctl.design"]
    assert "flexctl.plant.fe" in GRAPH["flexctl.plant"]                          # a lazy export table
    assert "flexctl._progress" in GRAPH["flexctl.report"]                        # a relative lazy export
    assert "flexctl.api" in GRAPH["flexctl"]                                     # the package's public names
    assert "flexctl.cli.report" in GRAPH["flexctl.cli"]                          # the subcommand table
    assert resolve("flexctl.plant.build_fe_model") == "flexctl.plant.fe"         # a lazy name, imported
    assert resolve("flexctl.load_design") == "flexctl.api"
    assert dynamic_imports(PACKAGE / "_lazy.py")                                # the lazy exports use importlib
    assert layer("flexctl.synthesis.lqg") == 4 and layer("flexctl.spec") == 1 and layer("flexctl.exceptions") == 0
    assert layer("flexctl.sweep") == layer("flexctl.api") == len(LAYERS) - 1


def test_every_module_has_a_layer():
    assert sorted(m for m in GRAPH if layer(m) is None) == []


def test_no_module_imports_a_later_layer():
    back = sorted(f"{m} -> {d}" for m, deps in GRAPH.items() for d in deps if layer(d) > layer(m))
    assert back == []


def test_the_loader_reaches_only_records_and_validation():
    """A loaded design is the loader's work alone: nothing design.py reaches, however
    indirectly, builds a plant, reduces, synthesizes, verifies or orchestrates."""
    outside = sorted(m for m in reachable("flexctl.design") if layer(m) > 1)
    assert outside == []
    assert importers_of(tuple(m for m in FILES if layer(m) > 1), LOADER) == []


@pytest.mark.parametrize("package", NUMERICAL)
def test_the_numerical_packages_never_import_the_loader_or_the_orchestrator(package):
    assert importers_of(("flexctl.design", "flexctl.pipeline"), (package,)) == []


def test_the_bottom_layers_have_no_import_cycle():
    """Records, validation, the loader and the plant import each other one way (the
    settings are read by synthesis, and never read synthesis back)."""
    low = [m for m in GRAPH if layer(m) <= 2]
    cycles = sorted(f"{m} <-> {d}" for m in low for d in GRAPH[m] if d in low and m in reachable(d) and m < d)
    assert cycles == []


def test_export_and_report_import_one_way():
    """The report runs the export (its section links the bundle); the export imports nothing of
    the report, however indirectly."""
    assert "flexctl.export" in GRAPH["flexctl.report.sections.export"]
    assert sorted(m for m in reachable("flexctl.export") if _within(m, ("flexctl.report",))) == []
    assert importers_of(("flexctl.report",), ("flexctl.export",)) == []


def test_the_report_does_not_import_the_command_line():
    assert importers_of(("flexctl.cli",), ("flexctl.report", "flexctl.sweep", "flexctl.tune",
                                           "flexctl.export", "flexctl.pipeline", "flexctl.api")) == []


def test_no_module_imports_by_a_string_but_the_listed_ones():
    found = {str(p.relative_to(PACKAGE)): d for p in FILES.values() if (d := dynamic_imports(p))}
    assert sorted(found) == sorted(STRING_IMPORTS), found


def _type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (getattr(test, "id", None) == "TYPE_CHECKING"
                                         or getattr(test, "attr", None) == "TYPE_CHECKING")


def import_time_statements(path: Path, calls: tuple[str, ...] = ()) -> list[ast.stmt]:
    """The import statements ``path`` runs when it is imported: at its top level, in class bodies and
    in ``if``/``try``/``with`` blocks there, not in functions and not under ``TYPE_CHECKING``; and those
    of its top-level functions named in ``calls`` (run too, e.g. a subcommand's ``add_arguments``)."""
    out, todo = [], list(ast.parse(path.read_text(encoding="utf-8")).body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out.append(node)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if node.name in calls:
                calls = tuple(c for c in calls if c != node.name)
                todo.extend(node.body)
        elif _type_checking(node):
            continue
        else:
            for field in ("body", "orelse", "finalbody", "handlers"):
                todo.extend(getattr(node, field, []) or [])
    return out


def _parents(module: str) -> set[str]:
    parts = module.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def import_time_edges(module: str, calls: tuple[str, ...] = ()) -> tuple[set[str], set[str]]:
    """(flexctl modules, other top-level packages) that importing ``module`` (and calling its functions
    ``calls``) imports itself; a lazily exported name counts as its submodule, a package's lazy table
    (loaded on first use) not."""
    flex, other = set(), set()
    package = _package_of(FILES[module])
    for node in import_time_statements(FILES[module], calls):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            target = _relative(package, node.level, node.module) if node.level else node.module or ""
            names = [target] + [f"{target}.{a.name}" for a in node.names]
        for n in names:
            if n == "flexctl" or n.startswith("flexctl."):
                r = resolve(n)
                flex |= {r} | _parents(r)
            elif n and n != "__future__":
                other.add(n.split(".")[0])
    return flex - {module}, other


def import_time_closure(module: str, calls: tuple[str, ...] = ()) -> set[str]:
    """Every flexctl module importing ``module`` and calling its functions ``calls`` loads."""
    seen, todo = {module}, [*_parents(module), *import_time_edges(module, calls)[0]]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(import_time_edges(m)[0])
    return seen


def test_the_import_time_reader_sees_top_level_imports_only():
    """Known cases: a top-level numpy import, numpy only inside functions, a TYPE_CHECKING import."""
    import sys

    assert "numpy" in import_time_edges("flexctl.plant.fe")[1]
    assert "control" in import_time_edges("flexctl.verification.modes")[1]
    assert "numpy" not in import_time_edges("flexctl.cli.design")[1]            # inside functions
    assert "flexctl.pipeline" in import_time_closure("flexctl.export.inloop")
    assert "flexctl.verification.harness" in GRAPH["flexctl.pipeline"]          # under TYPE_CHECKING: not
    assert "flexctl.verification.harness" not in import_time_closure("flexctl.pipeline")   # run at import
    assert {"flexctl", "flexctl.cli", "flexctl.cli._common"} <= import_time_closure("flexctl.cli.design")
    assert "flexctl.export" not in import_time_closure("flexctl.cli.export")       # imported in add_arguments
    assert "flexctl.export" in import_time_closure("flexctl.cli.export", ("add_arguments",))
    assert "numpy" not in sys.stdlib_module_names and "tomllib" in sys.stdlib_module_names


@pytest.mark.parametrize("command", sorted(command_modules(PACKAGE / "cli" / "__init__.py")))
def test_a_subcommand_module_imports_only_the_standard_library_when_loaded(command):
    """What ``flexctl CMD --help`` loads (the subcommand's module and what its ``add_arguments``
    imports, for its options) runs no import of a third-party package, however indirectly, and not the
    orchestrator: every heavy import of a command is inside its ``run``."""
    import sys

    closure = import_time_closure(command, ("add_arguments",))
    third_party = sorted(f"{m}: {p}" for m in closure
                         for p in import_time_edges(m, ("add_arguments",) if m == command else ())[1]
                         if p not in sys.stdlib_module_names)
    assert third_party == []
    assert "flexctl.pipeline" not in closure and "flexctl.spec" not in closure
