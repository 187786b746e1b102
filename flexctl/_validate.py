"""Shared validation of design-file tables.

Every loader in flexctl (arm, controller designs, sweeps) goes through
:func:`read_table`, so that every user error names the file, the dotted key,
the value and what is allowed, as one :class:`~flexctl.exceptions.DesignError`.

Importing the module loads only ``math`` and ``typing`` (the file readers' modules are
imported by :func:`load_toml`): the command line's ``--help`` reads its constants.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Callable, Mapping, NamedTuple

if TYPE_CHECKING:
    from pathlib import Path

from .exceptions import DesignError

__all__ = ["Field", "REQUIRED", "read_table", "load_toml", "positive", "nonnegative",
           "one_of", "in_range", "bounded", "all_of", "int_at_most", "int_at_least", "int_in_range",
           "name_check", "folder_name_check", "file_kind", "expect_kind", "load_named_file",
           "check_arguments", "check_record", "usable_cpus", "count_argument", "same_length", "channels",
           "check_budget", "format_bytes", "MEMORY_BUDGET", "FLOP_BUDGET", "SAMPLE_BUDGET", "STEP_BUDGET",
           "RUN_BUDGET", "MAX_FILE_BYTES", "NUMERIC_LIMIT", "NAME_MAX_CHARS", "FILE_KINDS", "MASS_MODELS",
           "BOUNDARY_CONDITIONS"]

#: Mass models of the FE model (an arm file's ``mass``; ``flexctl modes --mass``).
MASS_MODELS = ("lumped", "consistent")
#: Boundary conditions of the FE model (``flexctl modes --bc``; :mod:`flexctl.plant.fe`): the free
#: manipulator, both links clamped-clamped, link 2 clamped-free.
BOUNDARY_CONDITIONS = ("free", "ccc", "ccf")

#: Resource budgets every estimate is checked against before the allocation or run it
#: stands for (one array, one dense factorization, one simulated run).
MEMORY_BUDGET = 4 * 2**30          #: bytes of one array or matrix
FLOP_BUDGET = 2.0e12               #: floating-point operations of one dense factorization
SAMPLE_BUDGET = 1_000_000          #: controller samples of one simulated run
STEP_BUDGET = 4_000_000            #: nonlinear integrator steps of one simulated run
RUN_BUDGET = 100_000               #: plant variations (each a full verification) of one sweep or scenario set
MAX_FILE_BYTES = 1 * 2**20         #: size of a design file
#: largest magnitude of any design-file number (weights, gains, ...): beyond it products and
#: squares leave double precision
NUMERIC_LIMIT = 1.0e15
#: longest report or label name: a report folder ``.<name>.tmp-<pid>-<random>`` must stay a
#: valid file name (255 bytes on common file systems)
NAME_MAX_CHARS = 120


class _Required:
    def __repr__(self) -> str:  # pragma: no cover - cosmetic
        return "REQUIRED"


REQUIRED = _Required()

Check = Callable[[Any], str | None]


class Field(NamedTuple):
    """One key of a table: its type, default (or ``REQUIRED``), optional check (immutable).

    ``kind`` is one of ``float``, ``int``, ``str``, ``bool``, ``list[float]``,
    ``list[str]``, ``table`` (a nested mapping, returned as-is).
    ``check`` returns ``None`` when the value is fine, or the text of what is allowed.
    """

    kind: str
    default: Any = REQUIRED
    check: Check | None = None
    doc: str = ""


def positive(v: Any) -> str | None:
    return None if v > 0 else "must be > 0"


def nonnegative(v: Any) -> str | None:
    return None if v >= 0 else "must be >= 0"


def int_at_least(n: int) -> Check:
    def check(v: Any) -> str | None:
        return None if v >= n else f"must be an integer >= {n}"
    return check


def in_range(lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False, unit: str = "",
             why: str = "") -> Check:
    """``lo <= v <= hi`` (open ends on request); the message states the range, its unit and why."""
    def check(v: Any) -> str | None:
        ok_lo = v > lo if lo_open else v >= lo
        ok_hi = v < hi if hi_open else v <= hi
        if ok_lo and ok_hi:
            return None
        text = f"must lie in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        return text + (f" {unit}" if unit else "") + (f" ({why})" if why else "")
    return check


def bounded(lo: float, hi: float, unit: str = "", *, lo_open: bool = True, why: str = "") -> Check:
    """A physical range: ``lo < v <= hi`` (``lo <= v`` with ``lo_open=False``; no upper end with
    ``hi = math.inf``), as "must be > 0 and <= 100 m (why)" or "must be >= 2.5e-13 s (why)"."""
    def check(v: Any) -> str | None:
        if (v > lo if lo_open else v >= lo) and v <= hi:
            return None
        u = f" {unit}" if unit else ""
        upper = f" and <= {hi:g}{u}" if hi < math.inf else ""
        return f"must be {'>' if lo_open else '>='} {lo:g}{u}{upper}" + (f" ({why})" if why else "")
    return check


def all_of(*checks: Check) -> Check:
    """The first failing check's message."""
    def check(v: Any) -> str | None:
        for c in checks:
            msg = c(v)
            if msg is not None:
                return msg
        return None
    return check


def int_at_most(n: int) -> Check:
    def check(v: Any) -> str | None:
        return None if v <= n else f"must be an integer <= {n}"
    return check


def int_in_range(lo: int, hi: int, why: str = "") -> Check:
    """A whole number in ``[lo, hi]``."""
    def check(v: Any) -> str | None:
        if lo <= v <= hi:
            return None
        return f"must be an integer in [{lo}, {hi}]" + (f" ({why})" if why else "")
    return check


def name_check(v: Any) -> str | None:
    """A report or label name: 1 to :data:`NAME_MAX_CHARS` characters, at least one letter or digit."""
    if not v.strip():
        return "must be a non-empty name"
    if len(v) > NAME_MAX_CHARS:
        return (f"must be at most {NAME_MAX_CHARS} characters (this one has {len(v)}); it names the "
                "report folder")
    if not any(c.isalnum() for c in v):
        return "must hold at least one letter or digit (it names the report folder)"
    if any(ord(c) < 32 for c in v):
        return "must not hold control characters (tabs, newlines)"
    return None


def folder_name_check(v: Any) -> str | None:
    """A name that is one folder of a default output location (``sweeps/<name>``,
    ``export/<name>``): no path separator."""
    if "/" in v or "\\" in v:
        return "must not hold / or \\ (it names one folder of the default output location)"
    return None


def one_of(*choices: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in choices else "must be one of " + ", ".join(repr(c) for c in choices)
    return check


_MAX_LIST = 1000


def _coerce(kind: str, value: Any, file: str, key: str) -> Any:
    def bad(allowed: str) -> DesignError:
        return DesignError(file, key, _shown(value), allowed)

    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("must be a number")
        try:
            value = float(value)
        except OverflowError:                    # an integer beyond double precision
            raise bad(f"must be a number of magnitude at most {NUMERIC_LIMIT:g}") from None
        if not math.isfinite(value):
            raise bad("must be a finite number (no nan or inf)")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("must be an integer")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise bad("must be a string")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad("must be true or false")
        return value
    if kind == "list[float]":
        if not isinstance(value, list) or not value:
            raise bad("must be a non-empty list of numbers")
        if len(value) > _MAX_LIST:
            raise bad(f"must be a list of at most {_MAX_LIST} numbers")
        return tuple(_coerce("float", v, file, key) for v in value)
    if kind == "list[str]":
        if not isinstance(value, list) or not value:
            raise bad("must be a non-empty list of strings")
        if len(value) > _MAX_LIST:
            raise bad(f"must be a list of at most {_MAX_LIST} strings")
        return tuple(_coerce("str", v, file, key) for v in value)
    if kind == "table":
        if not isinstance(value, Mapping):
            raise bad("must be a table")
        return value
    raise AssertionError(f"unknown field kind {kind}")  # programming error


#: longest list and string an error message shows whole
_SHOWN_ITEMS = 8
_SHOWN_CHARS = 120


def _shown(value: Any) -> Any:
    """A value as an error message shows it, so that the message stays one readable line: a table
    (a misspelt ``[section]`` holds a whole section) as ``<table>``, an array of tables as
    ``<array of tables>``, a long list by its first elements and its length, a long string by
    its start and its length; anything else as is."""
    if isinstance(value, Mapping):
        return "<table>"
    if isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        return "<array of tables>"
    if isinstance(value, list) and len(value) > _SHOWN_ITEMS:
        head = ", ".join(repr(_shown(v)) for v in value[:_SHOWN_ITEMS // 2])
        return f"[{head}, ... ({len(value)} values)]"
    if isinstance(value, str) and len(value) > _SHOWN_CHARS:
        return f"{value[:_SHOWN_CHARS // 2]}... ({len(value)} characters)"
    return value


def read_table(data: Any, spec: Mapping[str, Field], *, file: str, prefix: str) -> dict[str, Any]:
    """Validate ``data`` (a TOML table) against ``spec``.

    Unknown keys, missing required keys, wrong types, NaN/inf and failed checks
    raise :class:`DesignError` naming ``file``, ``prefix.key``, the value and
    what is allowed.  Returns a dict with defaults filled in.
    """
    where = prefix if prefix else "<top level>"
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise DesignError(file, where, data, "must be a table")
    unknown = sorted(set(data) - set(spec))
    if unknown:
        k = unknown[0]
        raise DesignError(file, f"{prefix}.{k}" if prefix else k, _shown(data[k]),
                          "unknown key; allowed keys here: " + ", ".join(sorted(spec)))
    out: dict[str, Any] = {}
    for name, field in spec.items():
        key = f"{prefix}.{name}" if prefix else name
        if name not in data:
            if field.default is REQUIRED:
                raise DesignError(file, key, "<missing>", f"required ({field.kind})")
            out[name] = field.default
            continue
        value = _coerce(field.kind, data[name], file, key)
        vals = value if isinstance(value, tuple) else (value,)
        for i, v in enumerate(vals):
            msg = field.check(v) if field.check is not None else None
            if msg is None and isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) > NUMERIC_LIMIT:
                msg = (f"must be a number of magnitude at most {NUMERIC_LIMIT:g} (beyond it products and "
                       "squares leave double precision)")
            if msg is not None:            # a long list: the element at fault, not the list's start
                shown = _shown(data[name]) if len(vals) <= _SHOWN_ITEMS else f"{data[name][i]!r} at index {i} of {len(vals)}"
                raise DesignError(file, key, shown, msg)
        out[name] = value
    return out


def _python_value(value: Any, kind: str) -> Any:
    """A Python argument as the TOML value of a key of ``kind``: numpy integers as ``int``, other
    numpy and ``numbers.Real`` numbers as ``float`` (``bool`` as is, numpy booleans as ``bool``), a
    sequence of a list kind (tuple, list, array) as a list of such numbers."""
    import numbers
    import sys

    numpy = sys.modules.get("numpy")            # a numpy boolean exists only once numpy is imported

    def plain(v: Any) -> Any:
        if numpy is not None and isinstance(v, numpy.bool_):
            return bool(v)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or type(v) in (int, float):
            return v
        return int(v) if isinstance(v, numbers.Integral) else float(v)

    if kind.startswith("list[") and not isinstance(value, (str, bytes)) and hasattr(value, "__iter__"):
        return [plain(v) for v in value]
    return plain(value)


def check_arguments(values: Mapping[str, Any], spec: Mapping[str, Field], *, where: str = "<input>") -> dict[str, Any]:
    """Arguments of a Python call, or the fields of a record built in Python, checked as the
    design-file keys of ``spec`` are (:func:`read_table`: kind, finiteness, each key's check).

    Parameters
    ----------
    values : mapping
        Argument name -> value, names among ``spec``; numpy numbers and sequences are taken as
        the Python numbers and lists they hold; an absent name takes its ``Field`` default.
    spec : mapping
        Name -> :class:`Field`.
    where : str
        What the arguments belong to (``<input>`` for a function's, ``<Requirements>`` for a
        record's fields): the ``file`` of the error.

    Returns
    -------
    dict
        Name -> value as :func:`read_table` returns it (floats, ints, tuples for lists).

    Raises
    ------
    DesignError
        One line naming ``where``, the argument, its value and what is allowed.
    """
    return read_table({k: _python_value(v, spec[k].kind) if k in spec else v for k, v in values.items()}, spec,
                      file=where, prefix="")


def check_record(record: Any, spec: Mapping[str, Field], where: str,
                 given: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The fields of a frozen dataclass ``record`` named in ``spec`` (those in ``given`` when it is
    set) checked as the design-file keys of ``spec`` are (:func:`check_arguments`, a
    :class:`DesignError` naming ``where`` and the field), and stored back as checked: numpy
    numbers as Python's, sequences as tuples.  For a record's ``__post_init__``.

    Returns
    -------
    dict
        Field name -> checked value (defaults of ``spec`` for the names ``given`` leaves out).
    """
    values = check_arguments({f: getattr(record, f) for f in spec} if given is None else given, spec, where=where)
    for name, value in values.items():
        object.__setattr__(record, name, value)
    return values


def count_argument(name: str, value: Any, check: Check | None = None, *, where: str = "<input>") -> int:
    """A count argument of a public function (elements per link, modes): a whole number, numpy
    integers included, ``bool`` and fractions refused, >= 1 unless ``check`` says otherwise.

    Parameters
    ----------
    name : str
        The argument as the caller writes it (``n_elements``).
    value : object
        Its value.
    check : callable, optional
        The range (:func:`int_at_least`, :func:`int_in_range`; default ``int_at_least(1)``).
    where : str
        The ``file`` of the error (:func:`check_arguments`).

    Returns
    -------
    int
        ``value`` as a Python ``int``; a :class:`DesignError` (one line naming the argument, its
        value and what is allowed) otherwise.
    """
    return check_arguments({name: value}, {name: Field("int", check=check or int_at_least(1))}, where=where)[name]


def same_length(file: str, key: str, values: tuple, n: int, what: str, *, written: bool = True) -> tuple:
    """``values`` with one value per channel: ``n`` values, or one value for every channel.

    ``what`` names the channels (``one per joint: theta1, alpha``); ``written`` is false for a
    key the file leaves out (its default is what does not fit).  A long list is shown by its first
    values and its length, as :func:`read_table` shows it.
    """
    if len(values) == n:
        return values
    if len(values) == 1:
        return values * n
    allowed = (f"one value or {n} values" if n > 1 else "one value") + f" ({what})"
    raise DesignError(file, key, _shown(list(values)), allowed if written else
                      f"{allowed}; the key is left out and its default has {len(values)} values: write it")


def channels(what: str, names: tuple[str, ...] | list[str]) -> tuple[int, str]:
    """The number of channels and their description, for :func:`same_length`:
    ``(2, "one per joint: theta1, alpha")``."""
    return len(names), f"one per {what}: " + ", ".join(names)


#: the kinds of design file and the tables that mark each (first one decisive)
FILE_KINDS: dict[str, tuple[str, str]] = {
    "design": ("a controller design", "[design] (name, plant, controller), [reduction], [maneuver], ..."),
    "sweep": ("a sweep file", "[sweep] (name, design, samples, ...) and [parameters.<name>] tables"),
    "arm": ("an arm file", "[arm], [link1], [link2] and [masses]"),
}


def file_kind(data: Mapping[str, Any]) -> str | None:
    """``design``, ``sweep`` or ``arm`` by the tables a parsed file holds; ``None`` when none fits."""
    if "design" in data:
        return "design"
    if "sweep" in data:
        return "sweep"
    if any(k in data for k in ("link1", "link2", "arm", "masses")):
        return "arm"
    return None


def load_named_file(path: str | Path, kind: str, *, file: str, key: str, written: str) -> dict[str, Any]:
    """The parsed file ``path`` that key ``key`` of ``file`` names (as ``written``), which must be
    of ``kind`` (see :data:`FILE_KINDS`): a file of another kind, or TOML with none of the kinds'
    tables, is refused naming ``file``, its key and the value (not a key of the other file)."""
    data = load_toml(path)
    found = file_kind(data)
    if found != kind:
        what = FILE_KINDS[found][0] if found else "a file with none of these tables"
        raise DesignError(file, key, written, f"{FILE_KINDS[kind][0]}: {FILE_KINDS[kind][1]} ({path} is {what})")
    return data


def expect_kind(data: Mapping[str, Any], kind: str, file: str) -> None:
    """Raise a :class:`DesignError` when ``data`` is another kind of design file than ``kind``."""
    found = file_kind(data)
    if found is None or found == kind:
        return
    what, tables = FILE_KINDS[found]
    want, want_tables = FILE_KINDS[kind]
    raise DesignError(file, f"[{found}]", "<table>",
                      f"this is {what}; {want} has {want_tables}")


def format_bytes(n: float) -> str:
    """``n`` bytes as a short text with binary units (``7.3 TiB``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    raise AssertionError  # pragma: no cover


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity; the CPU count where there is none): the
    default and the cap of every local worker count."""
    import os

    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:                      # not Linux
        return max(os.cpu_count() or 1, 1)


def check_budget(file: str, key: str, value: Any, what: str, *, nbytes: float | None = None,
                 flops: float | None = None, samples: float | None = None, steps: float | None = None,
                 runs: float | None = None, runs_name: str = "sweep samples", allowed: str = "") -> None:
    """Raise a :class:`DesignError` when an estimate exceeds its budget.

    ``what`` names the computation the estimate stands for ("the dense eigen-analysis of
    402 coordinates"); ``nbytes``, ``flops``, ``samples`` and ``steps`` are estimates checked
    against :data:`MEMORY_BUDGET`, :data:`FLOP_BUDGET`, :data:`SAMPLE_BUDGET` and
    :data:`STEP_BUDGET`; ``runs`` (plant variations: sweep samples, scenarios) against :data:`RUN_BUDGET`.  The message
    names the key, the value, the estimate and the budget.
    """
    over = []
    if nbytes is not None and nbytes > MEMORY_BUDGET:
        over.append(f"an estimated {format_bytes(nbytes)} of memory (budget {format_bytes(MEMORY_BUDGET)})")
    if flops is not None and flops > FLOP_BUDGET:
        over.append(f"an estimated {flops:.2g} floating-point operations (budget {FLOP_BUDGET:.2g})")
    if samples is not None and samples > SAMPLE_BUDGET:
        over.append(f"{samples:.3g} controller samples (budget {SAMPLE_BUDGET:.3g})")
    if steps is not None and steps > STEP_BUDGET:
        over.append(f"{steps:.3g} nonlinear integrator steps (budget {STEP_BUDGET:.3g})")
    if runs is not None and runs > RUN_BUDGET:
        over.append(f"{runs:.3g} {runs_name} (budget {RUN_BUDGET:.3g})")
    if over:
        raise DesignError(file, key, value, f"{what} would need " + " and ".join(over)
                          + (f"; {allowed}" if allowed else ""))


def _decode(raw: bytes, file: str) -> str:
    """UTF-8 text of a design file (a UTF-8 byte-order mark is allowed)."""
    def bad(allowed: str) -> DesignError:
        return DesignError(file, "<file>", file, allowed)

    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise bad("must be UTF-8 text (this file is UTF-16 or UTF-32; save it as UTF-8)")
    if b"\0" in raw:
        raise bad("must be a TOML text file (this one holds NUL bytes: a binary file)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise bad(f"must be UTF-8 text (byte 0x{raw[exc.start]:02x} on line {line} is not)") from None
    if not text.strip():
        raise bad("must not be empty (a design file holds TOML tables such as [design] or [link1])")
    return text


def load_toml(path: str | Path, kind: str | None = None) -> dict[str, Any]:
    """Read a design file: the one reading path of flexctl.

    A missing file, a folder, a special file, a file over :data:`MAX_FILE_BYTES`, a file that
    is not UTF-8 text, an empty file, broken TOML and (with ``kind``, see :data:`FILE_KINDS`) a
    design file of another kind are each a :class:`DesignError` naming the file.
    """
    import tomllib
    from pathlib import Path

    p = Path(path)
    file = str(path)
    try:
        if p.is_dir():
            raise DesignError(file, "<file>", file, "must be a design file, not a folder")
        if p.exists() and not p.is_file():
            raise DesignError(file, "<file>", file, "must be a regular file (not a device, pipe or socket)")
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise DesignError(file, "<file>", file, "file not found") from None
    except OSError as exc:
        raise DesignError(file, "<file>", file, f"cannot be read ({exc.strerror or exc})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise DesignError(file, "<file>", file, f"a design file of at most {format_bytes(MAX_FILE_BYTES)}")
    text = _decode(raw, file)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DesignError(file, "<syntax>", str(exc), "must be valid TOML") from None
    except RecursionError:
        raise DesignError(file, "<syntax>", "<deeply nested>", "must be valid TOML of reasonable nesting") from None
    if kind is not None:
        expect_kind(data, kind, file)
    return data
