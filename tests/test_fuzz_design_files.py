"""Property-based fuzzing of design files and arm files (hypothesis).

Each example mutates a valid controller design or arm file (random types and values, missing
and extra keys, wrong and missing tables, tables replaced by values) or replaces the file by
broken TOML or random bytes, then runs ``flexctl design --check FILE`` in this process.  The
property: the run ends with exit 0 and one "valid" line, or exit 2 and exactly one line on
stderr that names the file at fault; never an exception escaping ``main`` (a traceback), and
never a hang (an alarm bounds each example).

Examples: 25 per property in the default (fast) run; the ``slow`` copies, run in CI, draw
``FLEXCTL_FUZZ_EXAMPLES`` (default 300) per property, 900 in all.  Both are drawn from a
fixed seed (``derandomize``) so a run is reproducible; ``FLEXCTL_FUZZ_RANDOM=1`` draws new
examples every run for a deeper search.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import signal
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexctl.cli import main
from flexctl.design import (DESIGN_SCHEMA, LIMITS_SCHEMA, MANEUVER_SCHEMA, MEASUREMENTS_SCHEMA, REDUCTION_SCHEMA,
                            REQUIREMENTS_SCHEMA, VERIFICATION_SCHEMA)
from flexctl.params import ARM_SCHEMA, LINK_SCHEMA, MASSES_SCHEMA
from flexctl.settings import SETTINGS

ROOT = Path(__file__).resolve().parents[1]
ARM_TEXT = (ROOT / "designs" / "seed_arm.toml").read_text()
DESIGN_TEXT = (ROOT / "designs" / "lqg.toml").read_text().replace('plant = "seed_arm.toml"', 'plant = "arm.toml"')
ARM = tomllib.loads(ARM_TEXT)
DESIGN = tomllib.loads(DESIGN_TEXT)

QUICK_EXAMPLES = 25
DEEP_EXAMPLES = int(os.environ.get("FLEXCTL_FUZZ_EXAMPLES", "300"))


def _fuzz(n: int):
    return settings(max_examples=n, deadline=None, derandomize=not os.environ.get("FLEXCTL_FUZZ_RANDOM"),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large], print_blob=True)
HANG_SECONDS = 120          # an example still running after this is a hang (a failure, not a timing)

ARM_TABLES = {"arm": ARM_SCHEMA, "link1": LINK_SCHEMA, "link2": LINK_SCHEMA, "masses": MASSES_SCHEMA}
DESIGN_TABLES = {"design": DESIGN_SCHEMA, "reduction": REDUCTION_SCHEMA, "measurements": MEASUREMENTS_SCHEMA,
                 "maneuver": MANEUVER_SCHEMA, "limits": LIMITS_SCHEMA, "requirements": REQUIREMENTS_SCHEMA,
                 "verification": VERIFICATION_SCHEMA,
                 **{kind: SETTINGS[kind].schema() for kind in ("lqg", "hinf", "mpc")}}


# ----------------------------------------------------------------------------- a TOML writer
def _string(s: str) -> str:
    """A TOML basic string: JSON's escapes, with characters beyond the BMP written as
    themselves (JSON's surrogate pairs are not TOML) and DEL escaped."""
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _string(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    return v.isoformat()                            # datetime, date, time


def dumps(data: dict) -> str:
    """TOML text of ``data``: top-level values first, then one ``[table]`` per mapping."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{_key(k)}]")
            lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- strategies
SPECIAL_FLOATS = [0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 1e15, 1e16, 1e-12, 1e-6, 0.5, 1.0, -1.0, 2.0,
                  3600.0, 3601.0, 1e6, 1e9, 1e12, math.nan, math.inf, -math.inf, 0.001, 0.005]
SPECIAL_INTS = [0, 1, 2, 3, 4, -1, 5, 100, 203, 1000, 10**5, 10**6, 2**31, 2**63 - 1, -(2**63)]
SPECIAL_STRINGS = ["", " ", "x" * 256, "lqg", "hinf", "mpc", "pid", "modal", "balanced", "band", "hinf",
                   "quintic", "waypoints", "theta1", "tip", "arm.toml", "d.toml", "missing.toml", "/dev/zero",
                   "/", "..", "sub", "consistent", "lumped", "é", "\n", "\t"]

scalars = st.one_of(
    st.sampled_from(SPECIAL_FLOATS), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(SPECIAL_INTS), st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from(SPECIAL_STRINGS), st.text(max_size=20), st.booleans(),
    st.datetimes(), st.dates())
values = st.one_of(scalars, st.lists(scalars, max_size=6),
                   st.dictionaries(st.text(min_size=1, max_size=8), scalars, max_size=3))


def _names(tables: dict) -> list[str]:
    return sorted({k for spec in tables.values() for k in spec})


def mutations(base: dict, tables: dict):
    """Lists of 1-5 edits of ``base``; most edit a key of the schema in its own table (so that
    the value checks, not the unknown-key check, are what the examples reach)."""
    table_names = st.one_of(st.sampled_from(sorted(tables)), st.text(min_size=1, max_size=10))
    key_names = st.one_of(st.sampled_from(_names(tables)), st.text(min_size=1, max_size=12))
    known = st.sampled_from(sorted(tables)).flatmap(
        lambda t: st.tuples(st.just(t), st.sampled_from(sorted(tables[t]) or ["x"])))
    set_known = st.tuples(st.just("set"), known, values).map(lambda o: ("set", *o[1], o[2]))
    edit = st.one_of(set_known, set_known, set_known, st.tuples(st.just("del"), known).map(lambda o: ("del", *o[1])))
    junk = st.one_of(
        st.tuples(st.just("set"), table_names, key_names, values),
        st.tuples(st.just("drop"), table_names),
        st.tuples(st.just("scalar-table"), table_names, scalars),
        st.tuples(st.just("top"), key_names, values),
    )
    # about one example in four also gets a structural edit (extra key, missing or wrong table)
    ops = st.tuples(st.lists(edit, min_size=1, max_size=4), st.one_of(st.none(), st.none(), st.none(), junk))
    return ops.map(lambda o: _apply(base, o[0] + ([o[1]] if o[1] is not None else [])))


def _apply(base: dict, ops: list) -> dict:
    data = json.loads(json.dumps(base))             # a deep copy (the bases hold only JSON types)
    for op in ops:
        if op[0] == "set":
            t = data.setdefault(op[1], {})
            if isinstance(t, dict):
                t[op[2]] = op[3]
        elif op[0] == "del":
            t = data.get(op[1])
            if isinstance(t, dict):
                t.pop(op[2], None)
        elif op[0] == "drop":
            data.pop(op[1], None)
        elif op[0] == "scalar-table":
            data[op[1]] = op[2]
        else:
            data[op[1]] = op[2]
    return data


def _broken(text: str):
    """Broken or foreign files: truncations, random bytes, random text."""
    return st.one_of(
        st.integers(min_value=0, max_value=len(text)).map(lambda n: text[:n].encode()),
        st.binary(max_size=300),
        st.text(max_size=300).map(lambda s: s.encode("utf-8", "surrogatepass")),
        st.tuples(st.integers(0, len(text)), st.sampled_from(["[", "]", "=", '"', "\x00", "[[x]]", "\n[design]\n"]))
        .map(lambda t: (text[:t[0]] + t[1] + text[t[0]:]).encode()),
        st.just(text.encode("utf-16")),
    )


# ----------------------------------------------------------------------------- the property
class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang(f"an example ran longer than {HANG_SECONDS} s")


def check_run(folder: Path, target: Path) -> None:
    """``flexctl design --check target``: exit 0 and one 'valid' line, or exit 2 and one line
    naming a file of this example (the design file or the arm file it names)."""
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG_SECONDS)
    cwd = os.getcwd()
    try:
        os.chdir(folder)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(["design", "--check", str(target)])
            except SystemExit as exc:               # argparse: cannot happen with these arguments
                code = exc.code
    finally:
        os.chdir(cwd)
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    o, e = out.getvalue(), err.getvalue()
    if code == 0:
        assert e == "" and o.count("\n") == 1 and ": valid: " in o, (o, e)
        return
    assert code == 2, (code, o, e)
    assert o == "" and e.endswith("\n") and e.count("\n") == 1, e
    assert "Traceback" not in e
    m = re.match(r"flexctl design: error: (?P<file>.+?): key '", e)
    assert m is not None, e
    named = Path(m["file"])
    assert named.name in ("d.toml", "a.toml", "arm.toml") or named.resolve().parent == folder.resolve() or \
        str(named) in ("/dev/zero", "/", ".."), e


def _design_case(data):
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        (folder / "arm.toml").write_text(ARM_TEXT)
        (folder / "d.toml").write_text(dumps(data), encoding="utf-8", errors="surrogatepass")
        check_run(folder, folder / "d.toml")


def _arm_case(data):
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        (folder / "a.toml").write_text(dumps(data), encoding="utf-8", errors="surrogatepass")
        check_run(folder, folder / "a.toml")


def _broken_case(raw, behind):
    """Broken bytes as the file itself, or as the arm file a valid design names."""
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        if behind:
            (folder / "arm.toml").write_bytes(raw)
            (folder / "d.toml").write_text(DESIGN_TEXT)
            check_run(folder, folder / "d.toml")
        else:
            (folder / "arm.toml").write_text(ARM_TEXT)
            (folder / "d.toml").write_bytes(raw)
            check_run(folder, folder / "d.toml")


DESIGNS = mutations(DESIGN, DESIGN_TABLES)
ARMS = mutations(ARM, ARM_TABLES)
BROKEN = (st.one_of(_broken(DESIGN_TEXT), _broken(ARM_TEXT)), st.booleans())

test_fuzzed_controller_designs = _fuzz(QUICK_EXAMPLES)(given(DESIGNS)(_design_case))
test_fuzzed_arm_files = _fuzz(QUICK_EXAMPLES)(given(ARMS)(_arm_case))
test_broken_files = _fuzz(QUICK_EXAMPLES)(given(*BROKEN)(_broken_case))
test_fuzzed_controller_designs_deep = pytest.mark.slow(_fuzz(DEEP_EXAMPLES)(given(DESIGNS)(_design_case)))
test_fuzzed_arm_files_deep = pytest.mark.slow(_fuzz(DEEP_EXAMPLES)(given(ARMS)(_arm_case)))
test_broken_files_deep = pytest.mark.slow(_fuzz(DEEP_EXAMPLES)(given(*BROKEN)(_broken_case)))


def test_the_writer_round_trips_the_seed_files():
    """The fuzz test's TOML writer is faithful: the unmutated files parse back equal and pass."""
    assert tomllib.loads(dumps(DESIGN)) == DESIGN and tomllib.loads(dumps(ARM)) == ARM
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        (folder / "arm.toml").write_text(dumps(ARM))
        (folder / "d.toml").write_text(dumps(DESIGN))
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            assert main(["design", "--check", str(folder / "d.toml")]) == 0
        assert "valid: a controller design" in out.getvalue()


@pytest.mark.parametrize("seed_case", ["design", "arm"])
def test_a_known_mutation_is_caught(seed_case):
    """The property is not vacuous: one mutation per file kind that must fail does fail."""
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        (folder / "arm.toml").write_text(ARM_TEXT)
        data = _apply(DESIGN if seed_case == "design" else ARM,
                      [("set", "maneuver", "hold", 1e9)] if seed_case == "design"
                      else [("set", "link1", "thickness", 1e300)])
        target = folder / ("d.toml" if seed_case == "design" else "a.toml")
        target.write_text(dumps(data))
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            assert main(["design", "--check", str(target)]) == 2
        assert ("maneuver.hold" if seed_case == "design" else "link1.thickness") in err.getvalue()
