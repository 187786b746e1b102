"""The public API (``import flexctl``): its names, the settings dataclasses, the syntheses and
``verify`` against the design-file route, and the numpydoc docstrings of every public name."""
from __future__ import annotations

import ast
import dataclasses
import doctest
import importlib
import inspect
import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import flexctl
from flexctl.design import load_design
from flexctl.pipeline import reduce_for, synthesize
from flexctl.exceptions import DesignError
from flexctl.settings import SETTINGS, HinfSettings, LQGSettings, MPCSettings
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs"
HEAVY = ("control", "scipy", "matplotlib", "cvxpy", "casadi", "dask", "numba")


# --------------------------------------------------------------------------- names and import cost
def test_import_flexctl_loads_no_numerical_library():
    probe = ("import sys, flexctl\n"
             f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_the_requirement_value_printer_loads_no_numerical_library():
    """The report's and the CLI's pass/fail lines print with value_text, also on a warm run that
    recomputes nothing: it must not pull in python-control (about a second at start-up)."""
    probe = ("import sys\nfrom flexctl.verification.metrics import value_text\n"
             f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_every_public_name_resolves():
    for name in flexctl.__all__:
        assert getattr(flexctl, name) is not None, name
    assert set(flexctl.__all__) <= set(dir(flexctl))
    with pytest.raises(AttributeError):
        flexctl.no_such_name        # noqa: B018


# --------------------------------------------------------------------------- settings
@pytest.mark.parametrize("kind", sorted(SETTINGS))
def test_settings_fields_are_the_schema(kind):
    cls = SETTINGS[kind]
    schema = cls.schema()
    fields = dataclasses.fields(cls)
    assert [f.name for f in fields] == list(schema)                      # same keys, same order
    for f in fields:
        assert f.default == schema[f.name].default, f.name                 # same defaults
    assert dict(cls()) == {k: fl.default for k, fl in schema.items()}


@pytest.mark.parametrize("kind", sorted(SETTINGS))
def test_design_file_loader_builds_the_settings(kind):
    spec = load_design(DESIGNS / f"{kind}.toml")
    s = spec.controller_settings
    assert type(s) is SETTINGS[kind]
    assert s == SETTINGS[kind].from_mapping(s.to_dict())                  # round trip through plain values
    assert json.loads(json.dumps(s.to_dict())) == s.to_dict()


def test_settings_validate_like_the_design_file():
    s = LQGSettings(q_tip=1e5, r=[100, 100])                               # lists and ints accepted
    assert s.r == (100.0, 100.0) and s["q_tip"] == 1e5 and s.variant == "discrete"
    with pytest.raises(DesignError, match=r"<LQGSettings>: key 'r'"):
        LQGSettings(r=(-1.0, 1.0))
    with pytest.raises(DesignError, match=r"<MPCSettings>: key 'solver'"):
        MPCSettings(solver="no-such-solver")
    with pytest.raises(DesignError, match="hinf.w1_gnai"):
        HinfSettings.from_mapping({"w1_gnai": 1.0}, file="x.toml")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.q_tip = 0.0
    assert s.replace(q_tip=0.0).q_tip == 0.0 and s.q_tip == 1e5
    with pytest.raises(DesignError, match=r"<LQGSettings>: key 'rolloff_hz'"):
        s.replace(rolloff_hz=-1.0)
    assert hash(s) == hash(LQGSettings(q_tip=1e5, r=(100.0, 100.0)))


def test_settings_field_docstrings_state_units_or_choices():
    """Every field has its own docstring (read from the source, as Sphinx reads it)."""
    for cls in SETTINGS.values():
        docs = _attribute_docstrings(cls)
        missing = [f.name for f in dataclasses.fields(cls) if not docs.get(f.name, "").strip()]
        assert missing == [], (cls.__name__, missing)


def _attribute_docstrings(cls: type) -> dict[str, str]:
    """``field -> docstring`` of the string literals that follow each annotated field, in ``cls``
    and the dataclasses it inherits fields from (as Sphinx reads an inherited attribute's)."""
    out: dict[str, str] = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        out.update(_own_attribute_docstrings(klass))
    return out


def _own_attribute_docstrings(cls: type) -> dict[str, str]:
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    out = {}
    for a, b in zip(body, body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and isinstance(b, ast.Expr) \
                and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
            out[a.target.id] = b.value.value
    return out


def test_every_settings_key_is_stated_once():
    """A key two tables share (the Kalman filter's) is one field with one docstring, inherited by
    both classes: no field is declared twice across the settings classes."""
    declared: dict[str, list[str]] = {}
    for klass in {k for cls in SETTINGS.values() for k in cls.__mro__ if dataclasses.is_dataclass(k)}:
        for name in _own_attribute_docstrings(klass):
            declared.setdefault(name, []).append(klass.__name__)
    shared = {"feedforward_bandwidth_hz", "measurement_noise", "noise_floor"}
    assert {n: c for n, c in declared.items() if n in shared} == {n: ["_FilterKeys"] for n in shared}
    lqg, mpc = dataclasses.fields(LQGSettings), dataclasses.fields(MPCSettings)
    assert [f.name for f in lqg[-3:]] == [f.name for f in mpc[-3:]] == sorted(shared, key=list(LQG_KEYS).index)
    assert lqg[-1] is mpc[-1]                                            # the same field object


#: the ``[lqg]`` keys in table order (the design-file schema's order)
LQG_KEYS = ("variant", "q_joint", "joint_weights", "q_joint_rate", "q_tip_deflection", "q_tip_rate", "q_tip",
            "q_tip_error_rate", "q_modal", "r", "integral", "q_integral", "process_noise", "process_noise_states",
            "estimator", "feedforward_disturbance", "rolloff_hz", "feedforward_prefilter", "feedforward_bandwidth_hz",
            "measurement_noise", "noise_floor")
#: the ``[mpc]`` keys in table order
MPC_KEYS = ("horizon", "solver", "formulation", "warm_start", "q_joint", "q_joint_rate", "joint_weights",
            "q_tip_deflection", "q_tip_rate", "q_tip", "r", "r_rate", "tip_deflection_limit", "soft_penalty",
            "soft_penalty_quadratic", "feedforward_preview", "static_correction", "offset_free", "disturbance",
            "process_noise",
            "disturbance_noise", "feedforward_disturbance", "state_noise", "feedforward_gain_std",
            "feedforward_bandwidth_hz",
            "measurement_noise", "noise_floor")


def test_settings_keep_the_table_order():
    """The shared filter keys come last in both tables, as in the design files' documentation."""
    assert tuple(LQGSettings.schema()) == tuple(f.name for f in dataclasses.fields(LQGSettings)) == LQG_KEYS
    assert tuple(MPCSettings.schema()) == tuple(f.name for f in dataclasses.fields(MPCSettings)) == MPC_KEYS


# --------------------------------------------------------------------------- synthesis: API == design file
@pytest.fixture(scope="module")
def seed():
    spec = load_design(DESIGNS / "lqg.toml")
    modal = flexctl.modal_analysis(flexctl.build_fe_model(spec.arm))
    red = flexctl.reduce_model(modal, n_modes=6, measure=False)
    return spec, modal, red


def _same_system(a, b, tol=1e-12):
    for x, y in zip((a.A, a.B, a.C, a.D), (b.A, b.B, b.C, b.D)):
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape
        assert np.allclose(x, y, rtol=tol, atol=tol * max(1.0, float(np.max(np.abs(y), initial=0.0))))


def test_api_lqg_equals_the_design_file_route(seed):
    spec, modal, red = seed
    assert red.system.nstates == 12
    _same_system(red.system, reduce_for(spec, CACHE).system, tol=0.0)             # the same design model
    K = flexctl.lqg(red.system, spec.measurements.outputs, spec.controller_settings, spec.sample_time,
                    noise_std=spec.measurements.noise_std)
    K0 = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    _same_system(K.lti, K0.lti)
    assert K.measurements == K0.measurements and K.dt == K0.dt and dict(K.settings) == dict(K0.settings)


def test_api_lqg_from_python_settings_equals_the_file(seed):
    """The same settings typed in Python give the same controller as the design file's table."""
    spec, modal, red = seed
    typed = LQGSettings(variant="discrete", joint_weights="rigid", q_joint=(100.0, 100.0), q_joint_rate=(0.0, 0.0),
                        q_tip=1e5, q_tip_deflection=0.0, r=(100.0, 100.0), rolloff_hz=10.0,
                        process_noise=(1e-8, 1e-8), process_noise_states=0.0, feedforward_disturbance=1.0,
                        measurement_noise=(0.1,))
    assert typed == spec.controller_settings
    K = flexctl.lqg(red.system, ("theta1", "alpha", "tip_deflection"), typed, 1e-3, noise_std=(1e-5,) * 3)
    _same_system(K.lti, synthesize(spec, reduce_for(spec, CACHE), CACHE).lti)


def test_api_mpc_equals_the_design_file_route(seed):
    _, modal, red = seed
    spec = load_design(DESIGNS / "mpc.toml")
    K = flexctl.mpc(red.system, spec.measurements.outputs, spec.controller_settings, spec.sample_time,
                    spec.torque_limit, noise_std=spec.measurements.noise_std, modal=modal, kept_modes=red.kept_modes)
    K0 = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    _same_system(K.factory.linear_equivalent, K0.factory.linear_equivalent)
    assert np.array_equal(K.factory.Dm, K0.factory.Dm)


@pytest.mark.slow
def test_api_hinf_equals_the_design_file_route(seed):
    _, modal, _ = seed
    spec = load_design(DESIGNS / "hinf.toml")
    assert spec.reduction.static_correction
    red = flexctl.reduce_model(modal, n_modes=6, static_correction=True, measure=False)
    K = flexctl.hinf(red.system, spec.measurements.outputs, spec.controller_settings, spec.sample_time,
                     modal=modal, kept_modes=red.kept_modes)
    K0 = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    _same_system(K.factory.linear_equivalent, K0.factory.linear_equivalent)


def test_synthesis_takes_one_documented_type(seed):
    spec, modal, red = seed
    meas = spec.measurements.outputs
    with pytest.raises(TypeError, match=r"control.StateSpace.*\.system"):
        flexctl.lqg(red, meas, spec.controller_settings, 1e-3)
    with pytest.raises(TypeError, match="LQGSettings"):
        flexctl.lqg(red.system, meas, dict(spec.controller_settings), 1e-3)
    with pytest.raises(TypeError, match="MPCSettings"):
        flexctl.mpc(red.system, meas, spec.controller_settings, 1e-3, (1.0, 0.5))
    with pytest.raises(ValueError, match="noise_std"):
        flexctl.lqg(red.system, meas, spec.controller_settings, 1e-3, noise_std=(1e-5,))
    corrected = flexctl.reduce_model(modal, n_modes=6, static_correction=True, measure=False)
    with pytest.raises(ValueError, match=r"^<HinfSettings>: key 'static_correction': value True: false when plant "
                                         r"already has a feedthrough D"):       # not added twice
        flexctl.hinf(corrected.system, meas, HinfSettings(), 1e-3, modal=modal, kept_modes=corrected.kept_modes)


# --------------------------------------------------------------------------- verify == harness
def _harness_and_api(spec, modal, red, plants):
    from flexctl.pipeline import verify_design

    K0 = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    harness = verify_design(spec, K0, plants, cache=CACHE)
    K = flexctl.lqg(red.system, spec.measurements.outputs, spec.controller_settings, spec.sample_time,
                    noise_std=spec.measurements.noise_std)
    ref = flexctl.reference(spec.arm, spec.maneuver, spec.sample_time)
    kw = dict(requirements=spec.requirements, noise_std=spec.measurements.noise_std, seed=spec.measurements.seed,
              settings=spec.verification)
    api = {"reduced": flexctl.verify(K, red.system, ref, spec.torque_limit, name="reduced",
                                     kept_modes=red.kept_modes, **kw)}
    if "linear" in plants:
        api["linear"] = flexctl.verify(K, flexctl.full_plant(modal), ref, spec.torque_limit, baseline=api["reduced"],
                                       **kw)
    return harness, api


def _json(summary: dict) -> str:
    return json.dumps(summary, sort_keys=True, default=lambda o: np.asarray(o).tolist())


def _assert_same_run(res, harness_result):
    assert _json(res.series.summary()) == _json(harness_result.summary())
    assert np.array_equal(res.series.tau, harness_result.tau)
    m = harness_result.metrics
    assert res.residual_vibration_mm == pytest.approx(1e3 * m["residual_vibration_m"], rel=1e-15)
    assert res.max_tip_error_mm == pytest.approx(1e3 * m["tip_error_max_m"], rel=1e-15)
    assert res.settling_time == m["settling_time_s"]
    assert res.min_damping == m["closed_loop"]["min_damping"]
    checks = {c["name"]: c for c in harness_result.checks}         # the requirement values the checks report
    for key in ("residual_vibration_mm", "settling_time", "final_tip_error_mm", "min_damping", "max_torque_fraction"):
        expected = checks[key]["value"]                                 # None: not measured (never settled)
        assert getattr(res, key) == (None if expected is None else pytest.approx(expected, rel=1e-15)), key
        assert res.check(key).passed == checks[key]["passed"]           # checked under the requirement's key
        assert res.check(key).value == expected and res.check(key).limit == checks[key]["limit"]
    assert [c.name for c in res.checks] == [c["name"] for c in harness_result.checks]
    assert res.passed == harness_result.passed
    d = res.to_dict()
    assert "series" not in d and d["residual_vibration_mm"] == res.residual_vibration_mm
    json.dumps(d)


def test_api_verify_equals_the_harness_on_the_design_model(seed):
    spec, modal, red = seed
    harness, api = _harness_and_api(spec, modal, red, ("reduced",))
    _assert_same_run(api["reduced"], harness["reduced"])


@pytest.mark.slow
def test_api_verify_equals_the_harness_on_the_full_linear_plant(seed):
    spec, modal, red = seed
    harness, api = _harness_and_api(spec, modal, red, ("reduced", "linear"))
    _assert_same_run(api["linear"], harness["linear"])
    assert api["linear"].series.metrics["discrepancy_tip_deflection_m"] > 0


def test_reference_equals_the_design_files(seed):
    from flexctl.verification import build_reference

    spec, _, _ = seed
    a, b = flexctl.reference(spec.arm, spec.maneuver, spec.sample_time), build_reference(spec)
    assert np.array_equal(a.tau_ff, b.tau_ff) and np.array_equal(a.q, b.q) and a.t_final == spec.maneuver.t_final


def test_verify_rejects_what_it_cannot_run(seed):
    spec, _, red = seed
    K = flexctl.lqg(red.system, spec.measurements.outputs, spec.controller_settings, spec.sample_time)
    ref = flexctl.reference(spec.arm, spec.maneuver, 2 * spec.sample_time)
    with pytest.raises(ValueError, match="controller runs at"):
        flexctl.verify(K, red.system, ref, spec.torque_limit)
    with pytest.raises(TypeError, match="StateSpace or an ArmParams"):
        flexctl.verify(K, red, flexctl.reference(spec.arm, spec.maneuver, spec.sample_time), spec.torque_limit)


# --------------------------------------------------------------------------- numpydoc docstrings
_SECTION = re.compile(r"^(?P<name>[A-Z][A-Za-z ]+)\n-{3,}$", re.M)

#: sections required of the API's functions, of the methods of the public classes, of the classes
#: (besides these, every function or method that returns a value needs Returns, and every one whose
#: body raises an exception needs Raises naming it)
FULL = ("Returns", "Raises", "Examples")
METHOD = ("Examples",)
CLASS = ("Examples",)


def _sections(doc: str) -> tuple[list[re.Match], dict[str, str]]:
    matches = list(_SECTION.finditer(doc))
    return matches, {m.group("name"): doc[m.end():nxt.start() if nxt else len(doc)]
                     for m, nxt in zip(matches, matches[1:] + [None])}


def _function_node(func) -> ast.FunctionDef | ast.AsyncFunctionDef:
    node = ast.parse(textwrap.dedent(inspect.getsource(func))).body[0]
    assert isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)), func
    return node


def _own_nodes(node: ast.AST):
    """The nodes of a function's body, not descending into nested functions, lambdas or classes."""
    for child in ast.iter_child_nodes(node):
        if not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            yield child
            yield from _own_nodes(child)


def returns_value(func) -> bool:
    """``func`` returns something: a return annotation other than None, or a ``return <value>``."""
    ann = inspect.signature(func).return_annotation
    if ann is not inspect.Signature.empty and ann not in (None, "None"):
        return True
    return any(isinstance(n, ast.Return) and n.value is not None
               and not (isinstance(n.value, ast.Constant) and n.value.value is None)
               for n in _own_nodes(_function_node(func)))


def raised_names(func) -> list[str]:
    """Names of the exception classes ``func``'s own body raises (``raise X(...)``, ``raise X``)."""
    out = []
    for n in _own_nodes(_function_node(func)):
        if isinstance(n, ast.Raise) and n.exc is not None:
            exc = n.exc.func if isinstance(n.exc, ast.Call) else n.exc
            name = exc.attr if isinstance(exc, ast.Attribute) else getattr(exc, "id", None)
            if name and name not in out:
                out.append(name)
    return out


def _executable_example(block: str) -> bool:
    """The Examples section runs something: a ``>>>`` statement that is neither a comment nor an import."""
    for line in block.splitlines():
        code = line.strip()[3:].strip() if line.strip().startswith(">>>") else ""
        if code and not code.startswith("#") and not re.match(r"(import|from)\s", code):
            return True
    return False


def docstring_problems(obj, need: tuple[str, ...]) -> list[str]:
    """What the numpydoc docstring of ``obj`` lacks: a summary line, the sections ``need``, an
    entry for every parameter (functions) or field (dataclasses; an attribute docstring counts),
    Returns when a function returns a value, Raises naming every exception its body raises, and
    in Examples a ``>>>`` statement that runs something (not a comment, not only an import)."""
    doc = inspect.getdoc(obj) or ""
    name = getattr(obj, "__qualname__", repr(obj))
    if not doc.strip():
        return [f"{name}: no docstring"]
    matches, sections = _sections(doc)
    problems = []
    if (matches and matches[0].start() == 0) or not doc.splitlines()[0].strip():
        problems.append(f"{name}: no summary line")
    need = tuple(need)
    raised = []
    if inspect.isfunction(obj):
        if returns_value(obj) and "Returns" not in need:
            need += ("Returns",)
        raised = raised_names(obj)
        if raised and "Raises" not in need:
            need += ("Raises",)
    problems += [f"{name}: no {s} section" for s in need if s not in sections]
    if "Raises" in sections:
        listed = {line.strip() for line in sections["Raises"].splitlines() if line.strip() and not line[0].isspace()}
        unlisted = [r for r in raised if r not in listed]
        if unlisted:
            problems.append(f"{name}: Raises does not name {', '.join(unlisted)}")
    documented = set()
    for sec in ("Parameters", "Attributes"):
        for line in sections.get(sec, "").splitlines():
            if line.strip() and not line[0].isspace():
                documented |= {p.strip().lstrip("*") for p in line.split(" : ")[0].split(",")}
    if inspect.isclass(obj):
        params = [f.name for f in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else []
        attr_docs = _attribute_docstrings(obj) if params else {}
    else:
        params = [p.name for p in inspect.signature(obj).parameters.values() if p.name not in ("self", "cls")]
        attr_docs = {}
    missing = [p for p in params if p not in documented and not attr_docs.get(p, "").strip()]
    if missing:
        problems.append(f"{name}: undocumented {', '.join(missing)}")
    if "Examples" in sections and not _executable_example(sections["Examples"]):
        problems.append(f"{name}: Examples without an executable '>>>' statement")
    return problems


def property_problems(prop: property, name: str) -> list[str]:
    """A property needs a docstring whose first line says what it is (and its unit)."""
    doc = inspect.getdoc(prop) or ""
    return [] if doc.strip() and doc.splitlines()[0].strip() else [f"{name}: no docstring"]


#: modules whose public functions and classes are documented with the API (docs/api.rst)
DOCUMENTED = ("flexctl.spec", "flexctl.pipeline")


def _public_names():
    """``(name, object, sections of a function)``: ``flexctl.__all__``, then the rest of :data:`DOCUMENTED`."""
    seen = set()
    for name in flexctl.__all__:
        obj = getattr(flexctl, name)
        seen.add(id(obj))
        yield name, obj, FULL
    for module_name in DOCUMENTED:
        module = importlib.import_module(module_name)
        for name in module.__all__:
            obj = getattr(module, name)
            if id(obj) not in seen and getattr(obj, "__module__", None) == module_name:
                seen.add(id(obj))
                yield f"{module_name}.{name}", obj, METHOD


def _public_api():
    """``(name, object, required sections)`` of every public name (:func:`_public_names`), the public
    methods of its classes (those defined in flexctl) and their properties (required sections None)."""
    for name, obj, function_sections in _public_names():
        if inspect.isfunction(obj):
            yield name, obj, function_sections
        elif inspect.isclass(obj) and not issubclass(obj, Exception):
            yield name, obj, CLASS
            seen = set()
            for klass in obj.__mro__:
                if not klass.__module__.startswith("flexctl"):
                    continue
                for mname, m in vars(klass).items():
                    if mname.startswith("_") or mname in seen:
                        continue
                    seen.add(mname)
                    m = m.__func__ if isinstance(m, (classmethod, staticmethod)) else m
                    if isinstance(m, property):
                        yield f"{name}.{mname}", m, None
                    elif inspect.isfunction(m):
                        yield f"{name}.{mname}", m, METHOD


_API = list(_public_api())


@pytest.mark.parametrize("name,obj,need", _API, ids=[n for n, _, _ in _API])
def test_public_docstrings_are_numpydoc(name, obj, need):
    if need is None:
        assert property_problems(obj, name) == []
    else:
        assert docstring_problems(obj, need) == []


def test_the_public_api_is_walked():
    """The walk reaches the methods and properties of the classes defined outside the API modules."""
    names = {n for n, _, _ in _API}
    assert {"lqg", "verify", "Controller", "Controller.discrete", "Controller.runtime", "Controller.order",
            "ArmParams.with_", "Reference.outputs", "Reference.n", "Verification.check",
            "Verification.from_result", "LQGSettings.replace", "ManeuverSpec.t_final", "flexctl.spec.DesignSpec",
            "flexctl.spec.TuneSpec.start", "flexctl.spec.design_outputs", "flexctl.pipeline.synthesize",
            "flexctl.pipeline.ModelCache.modal"} <= names


def test_docstring_check_finds_what_is_missing():
    """The checker reports a function without sections, an undocumented parameter, a bare class, an
    Examples block of comments only, a value returned without Returns, an exception raised without Raises."""
    def bare(x, y):
        """Do something."""

    def partial(x, y):
        """Do something.

        Parameters
        ----------
        x : int
            The x.

        Returns
        -------
        int

        Raises
        ------
        ValueError

        Examples
        --------
        >>> partial(1, 2)
        """

    def commented(x):
        """Do something.

        Parameters
        ----------
        x : int
            The x.

        Examples
        --------
        >>> import math  # commented(1)
        >>> # commented(1)
        >>>
        """
        if x < 0:
            raise ValueError(x)
        return x

    def listed(x) -> int:
        """Do something.

        Parameters
        ----------
        x : int
            The x.

        Returns
        -------
        int
            ``x``.

        Raises
        ------
        ValueError
            For a negative ``x``.

        Examples
        --------
        >>> listed(1)  # the same
        1
        """
        def inner():
            raise KeyError(x)          # a nested function's raise is not this function's
        if x < 0:
            raise ValueError(x)
        if x > 10:
            raise TypeError(x)
        return x

    @dataclasses.dataclass
    class Bare:  # noqa: D401
        """A thing."""

        a: int = 0

    probs = docstring_problems(bare, FULL)
    assert [p.split(": ")[1] for p in probs] == ["no Returns section", "no Raises section", "no Examples section",
                                                 "undocumented x, y"]
    assert [p.split(": ")[1] for p in docstring_problems(partial, FULL)] == ["undocumented y"]
    assert [p.split(": ")[1] for p in docstring_problems(commented, METHOD)] == [
        "no Returns section", "no Raises section", "Examples without an executable '>>>' statement"]
    assert [p.split(": ")[1] for p in docstring_problems(listed, METHOD)] == ["Raises does not name TypeError"]
    assert [p.split(": ")[1] for p in docstring_problems(Bare, CLASS)] == ["no Examples section", "undocumented a"]
    def quiet():
        """Do nothing."""

    assert docstring_problems(quiet, ()) == []                             # returns nothing, raises nothing
    assert property_problems(property(lambda self: 0), "p") == ["p: no docstring"]
    assert docstring_problems(flexctl.lqg, FULL) == []


def _run_doctests(module, skip=()) -> doctest.TestResults:
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in finder.find(module):
        if test.name.split(".")[-1] not in skip:
            runner.run(test)
    return runner.summarize(verbose=False)


@pytest.mark.parametrize("module", ["flexctl.settings", "flexctl.results", "flexctl.spec", "flexctl.params",
                                    "flexctl.pipeline", "flexctl.synthesis.controller",
                                    "flexctl.verification.reference", "flexctl.verification.metrics"])
def test_docstring_examples_run(module, monkeypatch):
    """The Examples blocks are doctests (run from the repository root, where they read designs/)."""
    monkeypatch.chdir(ROOT)
    res = _run_doctests(importlib.import_module(module))
    assert res.failed == 0 and res.attempted > 0


def test_api_docstring_examples_run(monkeypatch):
    monkeypatch.chdir(ROOT)
    res = _run_doctests(flexctl.api, skip=("hinf",))          # the SDP is exercised by the route test above
    assert res.failed == 0 and res.attempted >= 30
