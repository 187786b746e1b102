"""flexctl tune on one element of a list-valued key: ``[tune."r[1]"]``.

The small known problem of ``test_tune.py`` (one modelled flexible mode, the payload 0-5 g known
to the feed-forward) with its ``[tune]`` sub-tables replaced: the validation of element names,
the candidate's settings (only the named element changes, at known values of the box), the tuned
file's round trip, and the seeded search on the one-element list ``measurement_noise = [0.1]``,
whose element 0 is the whole key: the same search, evaluation for evaluation, as tuning the key.
"""
from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout

import pytest

from test_tune import _write

#: the small problem's [tune] table without its sub-tables
HEAD = "[tune]\nbudget = 16\nseed = 3\npopsize = 4\nconfirm_worst = 0\n"


def _design(folder, subtables: str, lqg: dict[str, str] | None = None):
    """The small design with ``subtables`` as its [tune] sub-tables and ``lqg`` lines replaced."""
    p = _write(folder)
    text = p.read_text()
    text = text[:text.index("[tune]")] + HEAD + subtables
    for old, new in (lqg or {}).items():
        assert old in text
        text = text.replace(old, new)
    p.write_text(text)
    return p


def _load(folder, subtables: str, lqg: dict[str, str] | None = None):
    from flexctl.design import load_design

    return load_design(_design(folder, subtables, lqg))


@pytest.mark.parametrize("subtables, key, value, allowed", [
    # the whole key and one of its elements, in either order
    ('[tune.r]\nrange = [1.0, 2.0]\n[tune."r[0]"]\nrange = [1.0, 2.0]\n', 'tune."r[0]"', "'<table>'",
     'either [tune.r] (every element of lqg.r takes one value) or [tune."r[i]"] tables (one element each), not both'),
    ('[tune."r[1]"]\nrange = [1.0, 2.0]\n[tune.r]\nrange = [1.0, 2.0]\n', "tune.r", "'<table>'", "not both"),
    # index past the end of the list the design writes
    ('[tune."r[2]"]\nrange = [1.0, 2.0]\n', 'tune."r[2]"', "2", "an index 0 to 1: lqg.r has 2 elements"),
    ('[tune."measurement_noise[1]"]\nrange = [1.0, 2.0]\n', 'tune."measurement_noise[1]"', "1",
     "an index 0 to 0: lqg.measurement_noise has 1 element (write one value per element to tune one of them)"),
    # an index on a scalar key
    ('[tune."q_tip[0]"]\nrange = [1.0, 2.0]\n', 'tune."q_tip[0]"', "0",
     "lqg.q_tip is a number, not a list: tune it as [tune.q_tip] without an index"),
    ('[tune."horizon_nope[0]"]\nrange = [1.0, 2.0]\n', 'tune."horizon_nope[0]"', "'<table>'", "a numeric key of the [lqg] table"),
    # malformed names
    ('[tune."r[-1]"]\nrange = [1.0, 2.0]\n', 'tune."r[-1]"', "'<table>'", "0-based whole-number index"),
    ('[tune."r[01]"]\nrange = [1.0, 2.0]\n', 'tune."r[01]"', "'<table>'", "0-based whole-number index"),
    ('[tune."r[]"]\nrange = [1.0, 2.0]\n', 'tune."r[]"', "'<table>'", "0-based whole-number index"),
    ('[tune."r[1][0]"]\nrange = [1.0, 2.0]\n', 'tune."r[1][0]"', "'<table>'", "0-based whole-number index"),
    ('[tune."r [1]"]\nrange = [1.0, 2.0]\n', 'tune."r [1]"', "'<table>'", "0-based whole-number index"),
    ('[tune."r[1.0]"]\nrange = [1.0, 2.0]\n', 'tune."r[1.0]"', "'<table>'", "0-based whole-number index"),
    ('[tune."r]"]\nrange = [1.0, 2.0]\n', 'tune."r]"', "'<table>'", "0-based whole-number index"),
    # the element's range passes the key's own check, as a whole key's does
    ('[tune."r[0]"]\nrange = [-1.0, 2.0]\nscale = "linear"\n', 'tune."r[0]".range', "[-1.0, 2.0]", "lqg.r must be > 0"),
    ('[tune."r[0]"]\nrange = [2.0, 1.0]\n', 'tune."r[0]".range', "[2.0, 1.0]", "high > low"),
    ('[tune."r[0]"]\nrange = [1.0, 2.0]\nstep = 1\n', 'tune."r[0]".step', "1", "unknown key"),
    # the design's own value (lqg.r = [100.0, 100.0]) outside the range: the search starts there
    ('[tune."r[1]"]\nrange = [1.0, 2.0]\n', "lqg.r[1]", "100.0",
     'a value within [tune."r[1]"] range = [1.0, 2.0]: the tuner starts from the design\'s own settings'),
    ('[tune.r]\nrange = [200.0, 300.0]\nscale = "linear"\n', "lqg.r", "[100.0, 100.0]",
     "a value within [tune.r] range = [200.0, 300.0]"),
])
def test_bad_element_name_is_one_line_exit_2(tmp_path, subtables, key, value, allowed):
    from flexctl.cli import main

    design = _design(tmp_path, subtables)
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        rc = main(["tune", str(design), "--out", str(tmp_path / "o.toml")])
    assert rc == 2
    line = err.getvalue().strip()
    assert "\n" not in line and f"{design}: key '{key}': value {value}: " in line and allowed in line, line


def test_element_names_are_the_tuned_parameters(tmp_path):
    spec = _load(tmp_path, '[tune."r[1]"]\nrange = [1.0, 1e4]\n'
                           '[tune."q_joint[0]"]\nrange = [10.0, 1000.0]\nscale = "linear"\n'
                           '[tune.q_tip]\nrange = [1e3, 1e7]\n')
    p = spec.tune.parameters
    assert spec.tune.names == ("r[1]", "q_joint[0]", "q_tip")
    assert [(q.key, q.index, q.size, q.kind) for q in p] == [
        ("r", 1, 2, "list[float]"), ("q_joint", 0, 2, "list[float]"), ("q_tip", None, 1, "float")]


def _other_keys_unchanged(before, after, changed):
    from flexctl.settings import SETTINGS

    for k in SETTINGS["lqg"].schema():
        if k not in changed:
            assert after[k] == before[k], k


@pytest.mark.parametrize("u, r1, qj0", [
    ((0.0, 0.0), 1.0, 10.0),          # the box's low corner
    ((1.0, 1.0), 1e4, 1000.0),        # the high corner
    ((0.5, 0.5), 100.0, 505.0),       # the centre: geometric mean (log), arithmetic mean (linear)
    ((1.0, 0.0), 1e4, 10.0),
    ((0.25, 0.75), 10.0, 752.5),
])
def test_candidate_sets_only_the_named_element(tmp_path, u, r1, qj0):
    from flexctl.tune.problem import candidate_spec

    spec = _load(tmp_path, '[tune."r[1]"]\nrange = [1.0, 1e4]\n'
                           '[tune."q_joint[0]"]\nrange = [10.0, 1000.0]\nscale = "linear"\n',
                 {"r = [100.0, 100.0]": "r = [100.0, 0.3]", "q_joint = [100.0, 100.0]": "q_joint = [0.1, 7.0]"})
    base = spec.controller_settings
    assert base["r"] == (100.0, 0.3) and base["q_joint"] == (0.1, 7.0)
    assert spec.tune.values(u) == {"r[1]": r1, "q_joint[0]": qj0}
    settings = spec.tune.settings(u, base)
    assert settings == {"r": (100.0, r1), "q_joint": (qj0, 7.0)}
    cand = candidate_spec(spec, settings).controller_settings
    assert cand["r"] == (100.0, r1) and cand["q_joint"] == (qj0, 7.0)
    _other_keys_unchanged(base, cand, ("r", "q_joint"))
    # the design's own point: each element's start value, clipped into its box
    assert list(spec.tune.start(base)) == [0.0, 0.0]      # 0.3 and 0.1 lie below their boxes


def test_whole_list_key_with_unequal_elements_is_one_line_exit_2(tmp_path):
    """Tuned as one number, every element of the key takes the candidate's value: a design whose
    elements differ is not a point of that search."""
    from flexctl.cli import main

    design = _design(tmp_path, '[tune.r]\nrange = [1.0, 1e4]\n', {"r = [100.0, 100.0]": "r = [100.0, 50.0]"})
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        rc = main(["tune", str(design), "--out", str(tmp_path / "o.toml")])
    line = err.getvalue().strip()
    assert rc == 2 and "\n" not in line, line
    assert line.startswith(f"flexctl tune: error: {design}: key 'lqg.r': value [100.0, 50.0]: one value in every element: "
                           '[tune.r] tunes lqg.r as one number (tune its elements with [tune."r[0]"] tables'), line


def test_a_range_end_as_the_tuner_rounds_it_is_inside(tmp_path):
    """A tuned file holds its values rounded to 4 significant digits: at a range end written with
    more digits (1.99996) the tuner's value (2.0) lies just past it, and the file can be tuned again;
    2.0001 cannot.  A design outside its ranges still loads (it is refused only for tuning)."""
    from flexctl.design import check_tune_start
    from flexctl.exceptions import DesignError
    from flexctl.tune.problem import build_problem

    sub = '[tune."r[1]"]\nrange = [1.0, 1.99996]\n'
    spec = _load(tmp_path, sub, {"r = [100.0, 100.0]": "r = [100.0, 2.0]"})
    assert spec.tune.parameters[0].value(1.0) == 2.0 > spec.tune.parameters[0].high
    check_tune_start(spec)
    outside = _load(tmp_path, sub, {"r = [100.0, 100.0]": "r = [100.0, 2.0001]"})
    assert outside.controller_settings["r"] == (100.0, 2.0001)
    for refuse in (check_tune_start, build_problem):
        with pytest.raises(DesignError, match=r"small.toml: key 'lqg.r\[1\]': value 2.0001: a value within "
                                              r'\[tune."r\[1\]"\] range = \[1.0, 1.99996\]: the tuner starts'):
            refuse(outside)


def test_start_point_reads_the_named_element(tmp_path):
    spec = _load(tmp_path, '[tune."process_noise[1]"]\nrange = [1e-10, 1e-6]\n'
                           '[tune."q_joint[0]"]\nrange = [10.0, 1000.0]\nscale = "linear"\n',
                 {"process_noise = [1e-8, 1e-8]": "process_noise = [1e-8, 4e-8]",
                  "q_joint = [100.0, 100.0]": "q_joint = [307.0, 5.0]"})
    start = spec.tune.start(spec.controller_settings)
    assert start[0] == pytest.approx(math.log10(400.0) / 4.0, rel=1e-14)    # 4e-8 in [1e-10, 1e-6], log
    assert start[1] == pytest.approx(297.0 / 990.0, rel=1e-14)               # 307 in [10, 1000], linear
    assert spec.tune.values(start) == {"process_noise[1]": 4e-8, "q_joint[0]": 307.0}


def test_two_elements_of_one_key_and_the_whole_key(tmp_path):
    from flexctl.tune.problem import candidate_spec

    spec = _load(tmp_path, '[tune."process_noise[1]"]\nrange = [1e-10, 1e-6]\n'
                           '[tune."process_noise[0]"]\nrange = [1e-9, 1e-7]\n'
                           '[tune.r]\nrange = [1.0, 1e4]\n')
    base = spec.controller_settings
    assert spec.tune.names == ("process_noise[1]", "process_noise[0]", "r")
    for u, pn1, pn0, r in (((0.0, 1.0, 0.5), 1e-10, 1e-7, 100.0), ((1.0, 0.0, 1.0), 1e-6, 1e-9, 1e4),
                           ((0.5, 0.5, 0.0), 1e-8, 1e-8, 1.0)):
        settings = spec.tune.settings(u, base)
        assert settings == {"process_noise": (pn0, pn1), "r": (r, r)}
        cand = candidate_spec(spec, settings).controller_settings
        assert cand["process_noise"] == (pn0, pn1) and cand["r"] == (r, r)
        _other_keys_unchanged(base, cand, ("process_noise", "r"))


def test_tuned_file_round_trips_other_elements_bit_identical(tmp_path):
    """The written file holds the list with the tuned elements and the start's other elements to
    the bit; it loads and verifies like any other, and its own start point is the candidate."""
    from flexctl.cli import main
    from flexctl.design import load_design
    from flexctl.tune.output import write_tuned_design
    from flexctl.tune.problem import build_problem, candidate_spec, evaluate_candidate

    # start values with long decimal expansions: only an exact write keeps them
    spec = _load(tmp_path, '[tune."r[1]"]\nrange = [1.0, 1e4]\n'
                           '[tune."measurement_noise[0]"]\nrange = [0.01, 10.0]\n',
                 {"r = [100.0, 100.0]": "r = [100.00000000000003, 3.0]", "q_tip = 1e5": "q_tip = 23040.0"})
    base = spec.controller_settings
    # r[1] = 100 and measurement noise 0.6267 with q_tip = 23040: a point of the small problem's
    # feasible band (test_tune.py's seeded search meets every requirement there)
    u = (0.5, spec.tune.parameters[1].unit(0.6267))
    settings = spec.tune.settings(u, base)
    out = tmp_path / "sub" / "small_tuned.toml"
    out.parent.mkdir()
    write_tuned_design(spec, settings, out, command="flexctl tune small.toml")
    text = out.read_text()
    assert '[tune."r[1]"]' in text and '[tune."measurement_noise[0]"]' in text and "# comment kept" in text
    again = load_design(out)
    tuned = again.controller_settings
    want = candidate_spec(spec, settings).controller_settings
    assert tuned["r"][0].hex() == base["r"][0].hex() == (100.00000000000003).hex()
    assert tuned["r"][1] == spec.tune.values(u)["r[1]"] != base["r"][1]
    assert tuned["measurement_noise"] == (spec.tune.values(u)["measurement_noise[0]"],)
    from flexctl.settings import SETTINGS

    for k in SETTINGS["lqg"].schema():
        a, b = tuned[k], want[k]
        if isinstance(a, tuple):
            assert [x.hex() if isinstance(x, float) else x for x in a] == \
                   [x.hex() if isinstance(x, float) else x for x in b], k
        else:
            assert a == b, k
    assert again.tune.names == spec.tune.names
    # the tuned file's own start point is the candidate: the same evaluation, bit for bit
    ev = evaluate_candidate(build_problem(spec), spec.tune.start(tuned))
    ev_again = evaluate_candidate(build_problem(again), again.tune.start(tuned))
    assert ev_again.values == ev.values == spec.tune.values(u)
    assert ev_again.objective == ev.objective
    assert [w for _, w, _ in ev_again.per_scenario] == [w for _, w, _ in ev.per_scenario]
    # and flexctl verify reports the nominal arm's worst normalized value the tuner measured
    from flexctl.tune.problem import normalized_value

    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = main(["verify", str(out), "--plant", "linear", "--json"])
    checks = json.loads(buf.getvalue())["plants"]["linear"]["checks"]
    assert spec.tune.values(u) == {"r[1]": 100.0, "measurement_noise[0]": 0.6267}
    assert ev.feasible and rc == 0
    worst = max(r for r in (normalized_value(c) for c in checks) if r is not None)
    assert worst == pytest.approx(ev.per_scenario[0][1], abs=1e-12)


def test_output_finds_the_table_after_a_quoted_element_header():
    """A ``[tune."r[1]"]`` header ends the controller's table: a key missing there is appended
    after the table's last line, not after the sub-table's."""
    from flexctl.tune.output import _set_keys

    lines = ["[lqg]", "q_tip = 1.0", "", '[tune."r[1]"]   # one element', "range = [1.0, 2.0]"]
    out = _set_keys(lines, "lqg", {"r": (1.0, 5.0), "q_tip": 2.0})
    assert out == ["[lqg]", "q_tip = 2.0", "r = [1.0, 5.0]", "", '[tune."r[1]"]   # one element',
                   "range = [1.0, 2.0]"]
    out = _set_keys(["[tune.'r[0]']", "range = [1.0, 2.0]", "[lqg]", "r = [1.0, 1.0]"], "lqg", {"r": (3.0, 1.0)})
    assert out == ["[tune.'r[0]']", "range = [1.0, 2.0]", "[lqg]", "r = [3.0, 1.0]"]


def test_element_zero_of_a_one_value_list_is_the_whole_key_search(tmp_path):
    """``measurement_noise = [0.1]``: tuning its element 0 is tuning the key; the seeded search gives
    the same candidates, evaluation for evaluation, and the tuner finds the feasible band the start
    (unstable) misses.  The summary and the report page name the parameter as written."""
    from flexctl.tune.problem import build_problem
    from flexctl.tune.report import tune_summary, write_tune_report
    from flexctl.tune.run import Executor, run_tune

    (tmp_path / "w").mkdir()
    (tmp_path / "e").mkdir()
    whole = _load(tmp_path / "w", '[tune.q_tip]\nrange = [1e3, 1e7]\n[tune.measurement_noise]\nrange = [0.01, 10.0]\n')
    elem = _load(tmp_path / "e", '[tune.q_tip]\nrange = [1e3, 1e7]\n[tune."measurement_noise[0]"]\nrange = [0.01, 10.0]\n')
    runs = {}
    for name, spec in (("whole", whole), ("elem", elem)):
        problem = build_problem(spec)
        with Executor(problem, workers=1) as ex:
            runs[name] = run_tune(problem, executor=ex, confirm_candidates=False)
            if name == "elem":
                write_tune_report(runs[name], tmp_path / "report", ex, out_file=tmp_path / "o.toml")
    w, e = runs["whole"], runs["elem"]
    assert e.start.values == {"q_tip": 1e5, "measurement_noise[0]": 0.1}
    assert e.start.status == "unstable" and e.start.rho_max > 1.0
    assert e.best.feasible and e.best.worst <= 1.0 and len(e.history) == 16
    assert [x.u for x in e.history] == [x.u for x in w.history]
    assert [x.objective for x in e.history] == [x.objective for x in w.history]
    assert [x.per_scenario for x in e.history] == [x.per_scenario for x in w.history]
    assert [x.values["measurement_noise[0]"] for x in e.history] == [x.values["measurement_noise"] for x in w.history]
    assert elem.tune.settings_of(e.best.values, elem.controller_settings) == \
        whole.tune.settings_of(w.best.values, whole.controller_settings)
    summary = tune_summary(e)
    assert summary["parameters"][1] == {"name": "measurement_noise[0]", "key": "measurement_noise", "index": 0,
                                        "range": [0.01, 10.0], "scale": "log"}
    assert set(summary["best"]["values"]) == {"q_tip", "measurement_noise[0]"}
    on_disk = json.loads((tmp_path / "report" / "tune.json").read_text())
    assert [p["name"] for p in on_disk["parameters"]] == ["q_tip", "measurement_noise[0]"]
    html = (tmp_path / "report" / "index.html").read_text()
    assert "measurement_noise[0] in [0.01, 10] (log)" in html


def test_cli_names_the_element_and_writes_the_list(tmp_path):
    """``flexctl tune`` end to end with an element tuned (requirements no candidate meets, so no
    nonlinear confirmation runs): exit 1, the printed summary and ``tune.json`` name ``r[1]``, and the
    written file holds r with the best candidate's element 1 and the start's element 0 to the bit."""
    from flexctl.cli import main
    from flexctl.design import load_design

    design = _design(tmp_path, '[tune.q_tip]\nrange = [1e3, 1e7]\n[tune."r[1]"]\nrange = [1.0, 1e4]\n',
                     {"r = [100.0, 100.0]": "r = [100.00000000000003, 100.0]",
                      "residual_vibration_mm = 0.6": "residual_vibration_mm = 0.001"})
    out = tmp_path / "small_tuned.toml"
    buf, err = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(buf):
        rc = main(["tune", str(design), "--out", str(out), "--budget", "2", "--workers", "1",
                   "--report", str(tmp_path / "report")])
    assert rc == 1 and "infeasible within 2 evaluations" in err.getvalue()
    summary = json.loads((tmp_path / "report" / "tune.json").read_text())
    best = summary["best"]["values"]
    assert [p["name"] for p in summary["parameters"]] == ["q_tip", "r[1]"] and set(best) == {"q_tip", "r[1]"}
    assert f"q_tip = {best['q_tip']:g}, r[1] = {best['r[1]']:g}" in buf.getvalue()
    spec = load_design(out)
    assert spec.expected == "fail"
    assert spec.controller_settings["r"][0].hex() == (100.00000000000003).hex()
    assert spec.controller_settings["r"][1] == best["r[1]"] and spec.controller_settings["q_tip"] == best["q_tip"]
    assert spec.tune.names == ("q_tip", "r[1]")
