"""The public API is typed: every parameter and return of every public name resolves to a real type.

The names walked are ``flexctl.__all__`` and the public functions and classes of
:mod:`flexctl.api`, :mod:`flexctl.results`, :mod:`flexctl.spec`, :mod:`flexctl.settings` and the
orchestrator :mod:`flexctl.pipeline`, with the fields, public methods and properties of each class.  Annotations are resolved with
``typing.get_type_hints`` in the namespace of the module that defines them plus the names that
module imports under ``if TYPE_CHECKING:`` (which keep ``import flexctl`` light), so a string
annotation naming a type that does not exist fails here.  ``Any`` is refused, at the top of an
annotation or inside it (``X | Any``, ``Mapping[str, Any]``), except where a value is genuinely
arbitrary: those are listed in :data:`ARBITRARY` with the reason.
"""
from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import sys
import typing
from typing import Any

import pytest

import flexctl

MODULES = ("flexctl.api", "flexctl.results", "flexctl.spec", "flexctl.settings", "flexctl.pipeline")

#: ``qualified name: annotated name -> why Any is the type`` (``return`` for the return value)
ARBITRARY = {
    "ArmParams.with_: changes": "new values of any fields, each of its own field's type (dataclasses.replace)",
    "_Settings.replace: changes": "new values of any fields, each of its own field's type (dataclasses.replace)",
    "_Settings.from_mapping: table": "a parsed TOML table: keys and values of any kind, validated by the schema",
    "_Settings.to_dict: return": "a JSON / TOML payload: numbers, strings, booleans and lists of numbers",
    "Verification.to_dict: return": "a JSON payload: numbers, strings, booleans, None and lists of dicts",
    "Controller.settings": "the settings it was built from, as a mapping: per-key values of any schema kind",
    "Controller.info": "a JSON-ready summary whose keys depend on the synthesis (gamma, horizon, poles, ...)",
    "TuneSpec.settings: return": "controller-table values: floats, ints or lists of floats, by the key's kind",
    "TuneSpec.start: settings": "a controller table: per-key values of any schema kind",
    "TuneSpec.settings: base": "a controller table: per-key values of any schema kind",
    "TuneSpec.settings_of: base": "a controller table: per-key values of any schema kind",
    "TuneSpec.settings_of: return": "controller-table values: floats, ints or lists of floats, by the key's kind",
}


def type_checking_namespace(module_name: str) -> dict[str, Any]:
    """The globals of ``module_name`` plus what it imports under ``if TYPE_CHECKING:``."""
    module = sys.modules.get(module_name) or importlib.import_module(module_name)
    ns = dict(vars(module))
    tree = ast.parse(inspect.getsource(module))
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            code = ast.Module(body=node.body, type_ignores=[])
            exec(compile(code, module.__file__, "exec"), ns)  # noqa: S102 - the module's own imports
    return ns


def contains_any(hint: object) -> bool:
    """``hint`` is ``Any`` or has ``Any`` among its arguments, at any depth."""
    if hint is Any:
        return True
    return any(contains_any(a) for a in typing.get_args(hint))


def _hints(func, module_name: str) -> dict[str, object]:
    return typing.get_type_hints(func, globalns={**func.__globals__, **type_checking_namespace(module_name)})


def function_problems(func, qualname: str) -> list[str]:
    """Unannotated or ``Any`` parameters and return of ``func`` (``qualname`` names it in messages)."""
    hints = _hints(func, func.__module__)
    problems = []
    sig = inspect.signature(func)
    names = [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")] + ["return"]
    for name in names:
        key = f"{qualname}: {name}"
        if name not in hints:
            if not (name == "return" and func.__name__ == "__init__"):
                problems.append(f"{key} not annotated")
        elif contains_any(hints[name]) and key not in ARBITRARY:
            problems.append(f"{key} is {hints[name]!r}")
    return problems


def class_problems(cls: type) -> list[str]:
    """Fields (dataclasses), public methods and properties of ``cls`` defined in flexctl."""
    problems = []
    if dataclasses.is_dataclass(cls):
        hints = typing.get_type_hints(cls, localns=type_checking_namespace(cls.__module__))
        for f in dataclasses.fields(cls):
            key = f"{cls.__name__}.{f.name}"
            if contains_any(hints[f.name]) and key not in ARBITRARY:
                problems.append(f"{key} is {hints[f.name]!r}")
    seen = set()
    for klass in cls.__mro__:
        if not klass.__module__.startswith("flexctl"):
            continue
        for name, member in vars(klass).items():
            generated_init = name == "__init__" and dataclasses.is_dataclass(klass)      # its fields are checked
            if name in seen or (name.startswith("_") and name != "__init__") or generated_init:
                continue
            seen.add(name)
            member = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
            if isinstance(member, property):
                member = member.fget
            if inspect.isfunction(member):
                problems += function_problems(member, f"{klass.__name__}.{name}")
    return problems


def _public_objects():
    objects = {}
    for name in flexctl.__all__:
        obj = getattr(flexctl, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            objects[f"{obj.__module__}.{obj.__qualname__}"] = obj
    for module_name in MODULES:
        module = importlib.import_module(module_name)
        for name in module.__all__:
            obj = getattr(module, name)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module_name:
                objects[f"{module_name}.{obj.__qualname__}"] = obj
    return sorted(objects.items())


PUBLIC = _public_objects()


@pytest.mark.parametrize("name,obj", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_public_annotations_are_real_types(name, obj):
    problems = class_problems(obj) if inspect.isclass(obj) else function_problems(obj, obj.__qualname__)
    assert problems == []


def test_the_walk_covers_the_api():
    names = {n.rsplit(".", 1)[-1] for n, _ in PUBLIC}
    assert {"lqg", "verify", "run_report", "Controller", "Reference", "ArmParams", "DesignSpec", "Verification",
            "LQGSettings", "TuneSpec", "design_outputs"} <= names


def test_every_arbitrary_entry_is_used():
    """Each listed exception is an annotation that really holds ``Any`` (none is stale)."""
    found = set()
    for _, obj in PUBLIC:
        classes = [k for k in obj.__mro__ if k.__module__.startswith("flexctl")] if inspect.isclass(obj) else []
        funcs = [(obj.__qualname__, obj)] if inspect.isfunction(obj) else []
        for klass in classes:
            if dataclasses.is_dataclass(klass):
                hints = typing.get_type_hints(klass, localns=type_checking_namespace(klass.__module__))
                found |= {f"{klass.__name__}.{f.name}" for f in dataclasses.fields(klass)
                          if contains_any(hints[f.name])}
            for name, m in vars(klass).items():
                m = m.__func__ if isinstance(m, (classmethod, staticmethod)) else m
                m = m.fget if isinstance(m, property) else m
                if inspect.isfunction(m):
                    funcs.append((f"{klass.__name__}.{name}", m))
        for qualname, func in funcs:
            found |= {f"{qualname}: {k}" for k, v in _hints(func, func.__module__).items() if contains_any(v)}
    assert sorted(set(ARBITRARY) - found) == []


def test_the_checks_see_any_and_missing_annotations():
    """A string annotation that resolves to Any, Any inside a union, and an unannotated parameter are reported;
    an annotation imported under TYPE_CHECKING resolves."""
    def untyped(a, b: "Any | None" = None) -> "int":
        return 0

    def typed(plant: "control.StateSpace", arm: "ArmParams") -> "Controller":  # noqa: F821 (the API's names)
        raise NotImplementedError

    untyped.__module__ = typed.__module__ = "flexctl.api"       # resolved in the API's namespace
    assert function_problems(untyped, "untyped") == ["untyped: a not annotated", f"untyped: b is {Any | None!r}"]
    assert function_problems(typed, "typed") == []
    assert contains_any(typing.Mapping[str, Any]) and not contains_any(tuple[float, ...])
    with pytest.raises(NameError):
        typing.get_type_hints(typed)                            # the TYPE_CHECKING names are needed
