"""The package's import graph: data flows one way, plant -> reduction -> synthesis ->
verification -> the orchestrator (flexctl.pipeline) -> report, sweeps, tuning, export, CLI.

Every ``import`` and ``from ... import`` statement of every module is read with ``ast``
(at the top, inside functions and under ``TYPE_CHECKING`` alike) and resolved to the
flexctl module it names.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "flexctl"

#: the layers, upstream first: a module may import its own layer and the ones before it
LAYERS = (
    ("flexctl.params", "flexctl.plant", "flexctl.lti", "flexctl.dynamics"),
    ("flexctl.reduction",),
    ("flexctl.synthesis",),
    ("flexctl.verification",),
    ("flexctl.pipeline",),
    ("flexctl.report", "flexctl.sweep", "flexctl.tune", "flexctl.export", "flexctl.cli", "flexctl.api"),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> set[str]:
    """The flexctl modules (and names in them) that ``path`` imports anywhere in its text."""
    name = module_name(path)
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            found.update(f"{target}.{a.name}" for a in node.names)
    return {m for m in found if m == "flexctl" or m.startswith("flexctl.")}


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


GRAPH = {module_name(p): imported_modules(p) for p in sorted(PACKAGE.rglob("*.py"))}


def _within(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def layer(module: str) -> int | None:
    return next((i for i, prefixes in enumerate(LAYERS) if _within(module, prefixes)), None)


def importers_of(targets: tuple[str, ...], among: tuple[str, ...]) -> list[str]:
    return sorted(f"{m} -> {d}" for m, deps in GRAPH.items() if _within(m, among)
                  for d in deps if _within(d, targets))


def test_the_reader_resolves_relative_and_function_level_imports():
    """The graph is not empty by accident: edges known to exist are found."""
    assert "flexctl.pipeline" in GRAPH["flexctl.report.stages"]                 # from ..pipeline import
    assert "flexctl.synthesis.hinf" in GRAPH["flexctl.pipeline"]                 # inside a function
    assert "flexctl.plant.modal" in GRAPH["flexctl.verification.harness"]
    assert "flexctl.spec" in GRAPH["flexctl.design"]
    assert dynamic_imports(PACKAGE / "_lazy.py")                                # the lazy exports use importlib
    assert layer("flexctl.synthesis.lqg") == 2 and layer("flexctl.spec") is None


def test_no_module_imports_a_later_layer():
    back = sorted(f"{m} -> {d}" for m, deps in GRAPH.items() for d in deps
                  if layer(m) is not None and layer(d) is not None and layer(d) > layer(m))
    assert back == []


@pytest.mark.parametrize("package", ["flexctl.plant", "flexctl.lti", "flexctl.dynamics", "flexctl.reduction",
                                     "flexctl.synthesis", "flexctl.verification"])
def test_the_numerical_packages_never_import_the_loader_or_the_orchestrator(package):
    assert importers_of(("flexctl.design", "flexctl.pipeline"), (package,)) == []


def test_the_loader_computes_no_pipeline_step():
    """design.py parses and validates; it imports no reduction, synthesis, verification or orchestrator."""
    assert importers_of(("flexctl.pipeline", "flexctl.reduction", "flexctl.synthesis", "flexctl.verification",
                         "flexctl.report", "flexctl.sweep", "flexctl.cli"), ("flexctl.design", "flexctl.spec")) == []


def test_the_report_does_not_import_the_command_line():
    assert importers_of(("flexctl.cli",), ("flexctl.report", "flexctl.sweep", "flexctl.tune",
                                           "flexctl.export", "flexctl.pipeline")) == []


def test_the_report_stages_import_what_they_run_by_name():
    files = [PACKAGE / "pipeline.py", *sorted((PACKAGE / "report").rglob("*.py"))]
    found = {str(p.relative_to(PACKAGE)): d for p in files if (d := dynamic_imports(p))}
    assert found == {}
