"""On-disk cache of expensive intermediate results, keyed by a hash of their inputs.

The key of an entry is the SHA-256 of (stage name, a canonical text of the inputs,
a fingerprint of the flexctl source code).  Any change of a parameter, of a setting
or of any flexctl module gives a new key, so a stale result is never returned.
Entries are pickles written atomically (temporary file + ``os.replace``); an entry
that cannot be read is recomputed.  Results that cannot be pickled are simply not
cached.
"""
from __future__ import annotations

import ast
import copyreg
import dataclasses
import hashlib
import io
import os
import pickle
import re
import tempfile
import types
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, TypeVar

import numpy as np

__all__ = ["Cache", "canonical", "input_hash", "source_fingerprint", "code_fingerprint", "module_closure",
           "DEFAULT_CACHE_DIR"]

DEFAULT_CACHE_DIR = Path(".flexctl-cache")

T = TypeVar("T")


def _rebuild_statespace(A, B, C, D, dt, inputs, outputs, states, name):
    import control

    return control.ss(A, B, C, D, dt, inputs=inputs, outputs=outputs, states=states, name=name)


def _reduce_statespace(sys: Any) -> tuple:
    # python-control's StateSpace holds local lambdas (not picklable): store its matrices and names
    return (_rebuild_statespace, (sys.A, sys.B, sys.C, sys.D, sys.dt, list(sys.input_labels),
                                  list(sys.output_labels), list(sys.state_labels), sys.name))


def _dumps(value: Any) -> bytes:
    """Pickle ``value``; python-control StateSpace objects by their matrices, dt and signal names
    (a private dispatch table: pickling elsewhere in the process is unchanged)."""
    import sys

    control = sys.modules.get("control")     # not loaded: the value holds no StateSpace
    buf = io.BytesIO()
    p = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
    p.dispatch_table = copyreg.dispatch_table.copy()
    if control is not None:
        p.dispatch_table[control.StateSpace] = _reduce_statespace
    p.dump(value)
    return buf.getvalue()


def canonical(obj: Any) -> str:
    """A canonical, exact text of ``obj`` for hashing.

    Dataclasses (their compared fields, by name), mappings (sorted keys), sequences, sets,
    numpy arrays (dtype, shape and bytes digest), floats by ``repr`` (exact); any other
    object by its type and ``repr``.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        parts = [f"{f.name}={canonical(getattr(obj, f.name))}" for f in dataclasses.fields(obj) if f.compare]
        return f"{type(obj).__name__}({','.join(parts)})"
    if isinstance(obj, dict):
        return "{" + ",".join(f"{canonical(k)}:{canonical(obj[k])}" for k in sorted(obj, key=str)) + "}"
    if isinstance(obj, (list, tuple)):
        return "[" + ",".join(canonical(v) for v in obj) + "]"
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return f"ndarray({a.dtype.str},{a.shape},{hashlib.sha256(a.tobytes()).hexdigest()})"
    if isinstance(obj, (bool, np.bool_)):
        return "true" if obj else "false"
    if isinstance(obj, (float, np.floating)):
        return repr(float(obj))
    if isinstance(obj, (int, np.integer)):
        return str(int(obj))
    if obj is None or isinstance(obj, str):
        return repr(obj)
    if isinstance(obj, Path):
        return repr(str(obj))
    if isinstance(obj, (set, frozenset)):
        return "{" + ",".join(sorted(canonical(v) for v in obj)) + "}"
    # anything else by type and repr: an object whose repr holds its address never hits the
    # cache (a miss, never a wrong hit)
    return f"{type(obj).__module__}.{type(obj).__qualname__}:{obj!r}"


#: Parts of flexctl that cannot change a computed result (writing, command line, sweeps);
#: left out of the fingerprint, except the report's adapter that computes the plant checks.
_NOT_COMPUTATION = ("report/", "cli/", "sweep/", "_progress.py")
_COMPUTATION_IN_REPORT = ("report/plant_checks.py", "report/cache.py")


@lru_cache(maxsize=32)
def source_fingerprint(deps: tuple[str, ...] | None = None) -> str:
    """SHA-256 over the computational ``.py`` files of flexctl (path and bytes).

    ``deps=None``: every module that computes a result (plant, reduction, synthesis,
    verification, dynamics, ...); the report writer, the command line and the sweeps
    are left out, so that editing a figure does not invalidate a cached convergence
    study.  ``deps``: only the files whose path (relative to the package) starts with
    one of these prefixes, e.g. ``("plant/", "params.py")`` for a stage that uses no more.
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if rel.startswith(_NOT_COMPUTATION) and rel not in _COMPUTATION_IN_REPORT:
            continue
        if deps is not None and not rel.startswith(deps):
            continue
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


_ROOT = Path(__file__).resolve().parents[1]          # the flexctl package folder


def _module_file(name: str) -> Path | None:
    """The source file of flexctl module ``name`` (``flexctl.a.b``), or None."""
    parts = name.split(".")
    if parts[0] != "flexctl":
        return None
    base = _ROOT.joinpath(*parts[1:])
    for p in (base.with_suffix(".py"), base / "__init__.py"):
        if p.is_file():
            return p
    return None


def _resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    if level == 0:
        return target or ""
    pkg = module.split(".") if is_package else module.split(".")[:-1]
    pkg = pkg[: len(pkg) - (level - 1)]
    return ".".join(pkg + ([target] if target else []))


_IMPORT = re.compile(r"^[ \t]*(?:from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]+)"
                     r"|import[ \t]+([^\n#]+))", re.M)
_MODULE_NAME = re.compile(r"[\"'](flexctl(?:\.\w+)+)[\"']")


def _export_target(package: str, relative: str) -> str:
    """The module ``importlib.import_module("." + relative, package)`` loads."""
    dots = len(relative) - len(relative.lstrip("."))
    return _resolve(package, True, dots + 1, relative.lstrip(".") or None)


@lru_cache(maxsize=None)
def _lazy_exports(package: str) -> dict[str, str]:
    """``name -> module`` of the names a package loads on first use (its ``_EXPORTS`` table for
    :func:`flexctl._lazy.lazy_exports`): ``{"name": "sub"}`` entries and
    ``**dict.fromkeys((names...), "sub")`` spreads, read from the source without importing it."""
    path = _module_file(package)
    if path is None or path.name != "__init__.py":
        return {}
    tree = ast.parse(path.read_text(encoding="utf-8"))
    table = next((node.value for node in tree.body if isinstance(node, ast.Assign)
                  and any(isinstance(t, ast.Name) and t.id == "_EXPORTS" for t in node.targets)), None)
    if not isinstance(table, ast.Dict):
        return {}
    out: dict[str, str] = {}
    for key, value in zip(table.keys, table.values):
        if key is not None:
            if isinstance(key, ast.Constant) and isinstance(value, ast.Constant):
                out[str(key.value)] = _export_target(package, str(value.value))
            continue
        # ``**dict.fromkeys((names...), "sub")``
        if isinstance(value, ast.Call) and len(value.args) == 2 and isinstance(value.args[1], ast.Constant) \
                and isinstance(value.args[0], (ast.Tuple, ast.List)):
            target = _export_target(package, str(value.args[1].value))
            out.update({str(e.value): target for e in value.args[0].elts if isinstance(e, ast.Constant)})
    return out


def _imported(base: str, name: str) -> set[str]:
    """What ``from base import name`` can load: the submodule ``base.name`` (all of its names
    loaded on first use when it is such a package: its attributes are used unseen), or the
    module a package ``base`` loads ``name`` from on first use."""
    sub = f"{base}.{name}"
    if _module_file(sub) is not None:
        return {sub, *_lazy_exports(sub).values()}
    lazy = _lazy_exports(base).get(name)
    return {lazy} if lazy else set()


@lru_cache(maxsize=None)
def _direct_dependencies(module: str) -> frozenset[str]:
    """flexctl modules that ``module`` can load: every import statement (at the top or inside a
    function), the parent packages, the submodules a package's names are loaded from on first
    use (:func:`flexctl._lazy.lazy_exports`), and every string naming a flexctl module
    (``importlib.import_module("flexctl.x")``, dispatch tables by controller kind).

    A text scan, not a parse: a match inside a docstring only adds a dependency (a key that
    changes more often than needed, never one that misses a change)."""
    path = _module_file(module)
    if path is None:
        return frozenset()
    return _scan(path.read_text(encoding="utf-8"), module, path.name == "__init__.py")


def _scan(text: str, module: str, is_package: bool) -> frozenset[str]:
    """The flexctl modules the source ``text`` of ``module`` can load (see :func:`_direct_dependencies`)."""
    found: set[str] = set(_MODULE_NAME.findall(text))
    for dots, target, names, plain in _IMPORT.findall(text):
        if plain:
            for n in plain.split(","):
                whole = n.split(" as ")[0].strip()
                found.add(whole)
                if not (module + ".").startswith(whole + "."):     # not the package's own text naming it
                    found.update(_lazy_exports(whole).values())
            continue
        base = _resolve(module, is_package, len(dots), target or None)
        found.add(base)
        for n in names.strip("()").split(","):
            if n.strip():
                found.update(_imported(base, n.split(" as ")[0].strip()))
    parents = {".".join(module.split(".")[:k]) for k in range(1, module.count(".") + 1)}
    return frozenset(m for m in found | parents if m != module and _module_file(m) is not None)


def module_closure(modules: Iterable[str]) -> tuple[str, ...]:
    """``modules`` and every flexctl module they can load, transitively, sorted."""
    seen: set[str] = set()
    todo = [m for m in modules if _module_file(m) is not None]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(_direct_dependencies(m) - seen)
    return tuple(sorted(seen))


def _code_units(code: Any) -> tuple[str, ...]:
    """``module`` for a module or a module name, ``module:qualname`` for a function or class."""
    items = code if isinstance(code, (tuple, list)) else (code,)
    units = []
    for c in items:
        if isinstance(c, str):
            units.append(c)
        elif isinstance(c, types.ModuleType):
            units.append(c.__name__)
        else:
            module = getattr(c, "__module__", None) or type(c).__module__
            qualname = getattr(c, "__qualname__", None)
            units.append(f"{module}:{qualname}" if qualname and "<lambda>" not in qualname.split(".")[0]
                         else module)
    return tuple(units)


_DEFINITION = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)


def _bound_names(node: ast.stmt) -> list[str]:
    """The names a top-level statement binds (a definition, an assignment, an import)."""
    if isinstance(node, _DEFINITION):
        return [node.name]
    if isinstance(node, ast.ImportFrom):
        return [a.asname or a.name for a in node.names if a.name != "*"] if node.module != "__future__" else []
    if isinstance(node, ast.Import):
        return [a.asname or a.name.split(".")[0] for a in node.names]
    targets = node.targets if isinstance(node, ast.Assign) else \
        [node.target] if isinstance(node, (ast.AnnAssign, ast.AugAssign)) else []
    return [n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)]


def _function_source(module: str, qualname: str) -> tuple[str, frozenset[str]] | None:
    """The source that defines function (or class) ``qualname`` of ``module``, and the flexctl
    modules it can load; None when it is not found in the module's text.

    The source is the function's own text, the import statements of the functions enclosing it
    (a nested function uses their imports), the module's classes and top-level statements other
    than definitions, assignments and imports, and every top-level function, value or import the
    reached text names, transitively; not the module's other functions nor the imports only
    they use."""
    path = _module_file(module)
    if path is None:
        return None
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text)
    bound: dict[str, list[ast.stmt]] = {}
    reached: list[ast.AST] = []
    for node in tree.body:
        names = _bound_names(node)
        if isinstance(node, ast.ImportFrom) and node.module == "__future__":
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)) and any(a.name == "*" for a in node.names):
            reached.append(node)    # binds names unseen
        elif names and not isinstance(node, ast.ClassDef):
            for n in names:
                bound.setdefault(n, []).append(node)
        else:               # classes and other statements: run on import or shared by every function
            reached.append(node)
    scope: list[ast.AST] = [tree]
    for part in (p for p in qualname.split(".") if p != "<locals>"):
        body = getattr(scope[-1], "body", [])
        node = next((n for n in body if isinstance(n, _DEFINITION) and n.name == part), None)
        if node is None:
            return None
        scope.append(node)
    target = scope[-1]
    reached += [n for enclosing in scope[1:-1] for n in enclosing.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    reached.append(target)
    seen: set[str] = set()
    todo = [n.id for node in reached for n in ast.walk(node) if isinstance(n, ast.Name)]
    while todo:
        name = todo.pop()
        if name in seen or name not in bound:
            continue
        seen.add(name)
        for node in bound[name]:
            if node not in reached:
                reached.append(node)
                todo.extend(n.id for n in ast.walk(node) if isinstance(n, ast.Name))
    lines = text.splitlines()

    def segment(node: ast.AST) -> str:         # whole lines, decorators included
        first = min([node.lineno, *(d.lineno for d in getattr(node, "decorator_list", ()))])
        return "\n".join(lines[first - 1:node.end_lineno])

    source = "\n".join(segment(node) for node in reached)
    return source, _scan(source, module, path.name == "__init__.py")


@lru_cache(maxsize=256)
def _closure_digest(units: tuple[str, ...]) -> str:
    """SHA-256 over the source of ``units`` (modules, or ``module:qualname`` functions: the text
    that defines the function, :func:`_function_source`) and every flexctl module they can load."""
    h = hashlib.sha256()
    start: set[str] = set()
    for u in units:
        module, _, qualname = u.partition(":")
        found = _function_source(module, qualname) if qualname else None
        if found is None:           # a module, or a function not found in its text: the whole module
            start.add(module)
            continue
        source, deps = found
        h.update(u.encode() + b"\0" + source.encode() + b"\0")
        start.update(deps)
    for m in module_closure(start):
        h.update(m.encode() + b"\0" + _module_file(m).read_bytes() + b"\0")
    return h.hexdigest()


def code_fingerprint(code: Any) -> str:
    """SHA-256 over the source of the code that computes a result: ``code`` (a function, a
    module, a module name, or a tuple of them) and every flexctl module it can load.

    A module brings its text and every module it can load; a function brings the text that
    defines it (its own, its module's classes and top-level statements, and the top-level
    functions, values and imports it names, transitively) and every module that text can load:
    editing another function of the same module, or a module only that function imports, does
    not change its fingerprint."""
    return _closure_digest(tuple(sorted(set(_code_units(code)))))


def input_hash(stage: str, inputs: Any, code: Any = None) -> str:
    """The cache key (hex SHA-256) of ``stage`` run on ``inputs`` by ``code`` (the function that
    computes it: its module and everything that module can load, :func:`code_fingerprint`);
    without ``code``, every computational module of flexctl (:func:`source_fingerprint`)."""
    fp = source_fingerprint() if code is None else code_fingerprint(code)
    text = f"{stage}\n{canonical(inputs)}\n{fp}"
    return hashlib.sha256(text.encode()).hexdigest()


class Cache:
    """A folder of cached stage results.

    Parameters
    ----------
    root : path
        Cache folder (created on first write).
    enabled : bool
        False: :meth:`get_or_compute` always computes and never writes (``--no-cache``).
    """

    def __init__(self, root: str | Path = DEFAULT_CACHE_DIR, enabled: bool = True):
        self.root = Path(root)
        self.enabled = bool(enabled)
        self.hits: list[str] = []
        self.misses: list[str] = []

    def path(self, stage: str, key: str) -> Path:
        return self.root / stage / f"{key}.pkl"

    def load(self, stage: str, key: str) -> tuple[bool, Any]:
        """``(True, value)`` when a readable entry exists, else ``(False, None)``."""
        if not self.enabled:
            return False, None
        p = self.path(stage, key)
        try:
            with p.open("rb") as fh:
                return True, pickle.load(fh)
        except FileNotFoundError:
            return False, None
        except Exception:       # truncated or incompatible entry: recompute
            return False, None

    def store(self, stage: str, key: str, value: Any) -> bool:
        """Write an entry atomically; False when the value cannot be pickled."""
        if not self.enabled:
            return False
        try:
            data = _dumps(value)
        except Exception:
            return False
        p = self.path(stage, key)
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=".tmp-", suffix=".pkl")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return True

    def get_or_compute(self, stage: str, inputs: Any, compute: Callable[[], T], code: Any = None,
                       keep: Callable[[T], bool] | None = None) -> tuple[T, bool]:
        """The cached result of ``stage`` on ``inputs``, or ``compute()`` stored.

        ``code`` is what computes it (a function, module or module name, or a tuple of them):
        the key holds the source of its modules and of every flexctl module they can load.
        ``keep(value)`` False: the computed value is returned but not stored.

        Returns
        -------
        (value, hit) : tuple
            ``hit`` is True when the value came from disk.
        """
        key = input_hash(stage, inputs, code)
        hit, value = self.load(stage, key)
        if hit:
            self.hits.append(stage)
            return value, True
        value = compute()
        if keep is None or keep(value):
            self.store(stage, key, value)
        self.misses.append(stage)
        return value, False
