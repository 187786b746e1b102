"""The report machinery: HTML writer, atomic folders, progress, plant checks, the driver."""
import base64
import io
import json
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from flexctl.cli import main
from flexctl.exceptions import DesignError
from flexctl.report import Figure, Paragraph, Section, Table, atomic_directory, run_report
from flexctl.report.html import format_cell, render_page
from flexctl.report.plant_checks import closed_form_inertias
from flexctl._progress import Progress
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"


class _Cells(HTMLParser):
    """Numeric table cells (<td class="num">) per table id, and every img src."""

    def __init__(self):
        super().__init__()
        self.tables, self.imgs, self._t, self._num, self.links = {}, [], None, False, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self._t = a.get("id", "")
            self.tables.setdefault(self._t, [])
        elif tag == "td":
            self._num = a.get("class") == "num"
        elif tag == "img":
            self.imgs.append(a["src"])
        for k in ("src", "href"):
            if k in a:
                self.links.append(a[k])

    def handle_data(self, data):
        if self._num and self._t is not None:
            self.tables[self._t].append(data)
            self._num = False


def _parse(path):
    p = _Cells()
    p.feed(Path(path).read_text(encoding="utf-8"))
    return p


def _numbers(obj):
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return []
    if isinstance(obj, (int, float)):
        return [float(obj)]
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in _numbers(v)]
    return [x for v in obj for x in _numbers(v)]


def _half_ulp(text):
    """Half a unit of the last digit shown in ``text`` (e.g. '6.64' -> 0.005, '1.5e-16' -> 0.05e-16)."""
    mant, _, exp = text.lower().partition("e")
    decimals = len(mant.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals + (int(exp) if exp else 0))


def _arm_file(tmp_path, name="coarse", **changes):
    text = (ROOT / "designs" / "seed_arm.toml").read_text()
    for key, value in changes.items():
        text = re.sub(rf"^{key} = .*$", f"{key} = {value}", text, flags=re.M)
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


# --------------------------------------------------------------------------- writer
def test_format_cell():
    assert format_cell(0.123456789) == ("0.123457", "num")
    assert format_cell(True) == ("PASS", "pass") and format_cell(False) == ("FAIL", "fail")
    assert format_cell(None)[0] == "\u2014" and format_cell(7) == ("7", "num")
    assert format_cell(float("inf"))[0] == "inf"


def test_table_rejects_ragged_rows():
    with pytest.raises(ValueError, match="2 cells, expected 3"):
        Table(("a", "b", "c"), ((1, 2),))


def test_section_status_is_checked():
    with pytest.raises(ValueError, match="must be one of"):
        Section("x", "X", status="great")


def test_page_is_self_contained_and_escaped():
    png = PNG + b"payload"
    s = Section("s", "S <&>", "pass", (Paragraph("a < b"), Table(("x",), ((1.5,),), id="requirements"),
                                        Figure("f", png, "cap")))
    page = render_page("t", "pass", "ok", [s])
    assert "S &lt;&amp;&gt;" in page and "a &lt; b" in page
    assert 'id="requirements"' in page
    (src,) = re.findall(r'src="([^"]+)"', page)
    assert src.startswith("data:image/png;base64,")
    assert base64.b64decode(src.split(",", 1)[1]) == png
    assert "http://" not in page and "https://" not in page


# --------------------------------------------------------------------------- atomic writes
def test_atomic_directory_replaces_or_keeps(tmp_path):
    target = tmp_path / "r"
    with atomic_directory(target) as d:
        (d / "index.html").write_text("one")
    assert (target / "index.html").read_text() == "one"
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with atomic_directory(target) as d:
                (d / "index.html").write_text("half")
                raise exc
        assert (target / "index.html").read_text() == "one"
    with atomic_directory(target) as d:
        (d / "index.html").write_text("two")
    assert (target / "index.html").read_text() == "two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]       # no temporary folders left


# --------------------------------------------------------------------------- progress
class _TTY(io.StringIO):
    def isatty(self):
        return True


def test_progress_only_on_a_terminal():
    for stream, quiet, expect in ((io.StringIO(), False, False), (_TTY(), True, False), (_TTY(), False, True)):
        p = Progress(quiet=quiet, stream=stream)
        with p.stage("design: plant", total=2) as bar:
            bar.advance()
            bar.advance()
        out = stream.getvalue()
        assert bool(out) == expect
        if expect:
            assert "design: plant" in out and re.search(r"done\s+\d+\.\d s\n$", out)


# --------------------------------------------------------------------------- plant checks
def test_closed_form_inertias_of_the_seed_arm(seed_arm):
    m, inertia = closed_form_inertias(seed_arm)
    assert m == pytest.approx(0.09452, abs=1e-5)           # the seed arm: 0.09452 kg per link
    assert inertia == pytest.approx(0.0248, abs=5e-5)      # paper: 0.0248 kg m^2
    # a 20 g tip payload adds m L^2 about joint 1 (L = 0.8874 m)
    m2, i2 = closed_form_inertias(seed_arm.with_(payload_mass=0.02))
    assert m2 - m == pytest.approx(0.02) and i2 - inertia == pytest.approx(0.02 * 0.8874**2)


# --------------------------------------------------------------------------- the driver
@pytest.fixture(autouse=True)
def short_convergence_sweep(monkeypatch):
    """A three-mesh convergence study (40, 50, 60 elements: recommends 50) keeps these tests fast."""
    import flexctl.report.stages as stages

    monkeypatch.setattr(stages, "CONVERGENCE_ELEMENTS", (40, 50, 60))
    monkeypatch.setattr(stages, "CONVERGENCE_PULSE_ELEMENTS", (50,))


@pytest.fixture(scope="module")
def plant_report(tmp_path_factory):
    """One plant-only report of the seed arm, with its cache."""
    import flexctl.report.stages as stages

    tmp = tmp_path_factory.mktemp("plant_report")
    mp = pytest.MonkeyPatch()
    mp.setattr(stages, "CONVERGENCE_ELEMENTS", (40, 50, 60))
    mp.setattr(stages, "CONVERGENCE_PULSE_ELEMENTS", (50,))
    arm = _arm_file(tmp)
    code = run_report([arm], tmp / "reports", cache_dir=tmp / "cache", quiet=True)
    mp.undo()
    return tmp, arm, code


def test_plant_only_report_end_to_end(plant_report):
    tmp_path, arm, code = plant_report
    out = tmp_path / "reports"
    assert code == 0
    page = out / "coarse" / "index.html"
    metrics = json.loads((out / "coarse" / "metrics.json").read_text())
    assert metrics["status"] == "pass"
    parsed = _parse(page)
    assert parsed.imgs and all(s.startswith("data:image/png;base64,") for s in parsed.imgs)
    assert all(base64.b64decode(s.split(",", 1)[1]).startswith(PNG) for s in parsed.imgs)
    assert all(link.startswith(("data:", "#")) for link in parsed.links)     # no network, no files
    # every number of every table of the page is in metrics.json, table by table
    tables = {tid: t for s in metrics["sections"].values() for tid, t in s["tables"].items()}
    for tid, shown in parsed.tables.items():
        exported = np.array(_numbers(tables[tid]["rows"]))
        for text in shown:
            assert np.min(np.abs(exported - float(text))) <= _half_ulp(text) * (1 + 1e-9), (tid, text)
    freqs = metrics["sections"]["plant"]["metrics"]["frequencies_hz"]
    assert freqs[:2] == [0.0, 0.0] and 8.1 < freqs[2] < 8.3        # first vibration mode ~8.21 Hz
    summary = json.loads((out / "summary.json").read_text())
    assert [d["name"] for d in summary["designs"]] == ["coarse"]
    assert 'href="coarse/index.html"' in (out / "index.html").read_text()


def _strip_run(page):
    return re.sub(r'<section id="run">.*?</section>', "", page, flags=re.S)


def test_second_run_uses_the_cache_and_gives_the_same_page(plant_report, tmp_path):
    src, arm, _ = plant_report
    out, cache = tmp_path / "reports", tmp_path / "cache"
    shutil.copytree(src / "cache", cache)
    first = (src / "reports" / "coarse" / "index.html").read_text()
    run_report([arm], out, cache_dir=cache, quiet=True)
    m = json.loads((out / "coarse" / "metrics.json").read_text())
    assert {s["stage"]: s["cached"] for s in m["sections"]["run"]["metrics"]["stages"]} == \
        {"plant": True, "convergence": True}
    assert _strip_run((out / "coarse" / "index.html").read_text()) == _strip_run(first)


@pytest.mark.slow
def test_no_cache_run_gives_the_same_page(plant_report, tmp_path):
    src, arm, _ = plant_report
    out = tmp_path / "reports"
    run_report([arm], out, cache=False, cache_dir=tmp_path / "nocache", quiet=True)
    m = json.loads((out / "coarse" / "metrics.json").read_text())
    assert not any(s["cached"] for s in m["sections"]["run"]["metrics"]["stages"])
    assert _strip_run((out / "coarse" / "index.html").read_text()) == \
        _strip_run((src / "reports" / "coarse" / "index.html").read_text())
    assert not (tmp_path / "nocache").exists()


def test_failing_check_gives_exit_1(tmp_path):
    arm = _arm_file(tmp_path, "ten", elements_per_link=10)     # the study recommends 50
    code = run_report([arm], tmp_path / "r", cache_dir=tmp_path / "c", quiet=True)
    assert code == 1
    m = json.loads((tmp_path / "r" / "ten" / "metrics.json").read_text())
    assert m["status"] == "fail" and m["sections"]["convergence"]["status"] == "fail"


def test_bad_input_exit_2_one_line_nothing_written(tmp_path, capsys):
    good = _arm_file(tmp_path)
    bad = _arm_file(tmp_path, "bad", thickness=-0.0006)
    out = tmp_path / "r"
    with pytest.raises(DesignError, match="thickness"):
        run_report([good, bad], out, cache_dir=tmp_path / "c", quiet=True)
    assert not out.exists()
    code = main(["report", str(good), str(bad), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "link1.thickness" in err
    assert "Traceback" not in err and not out.exists()
    assert main(["report", str(tmp_path / "absent.toml"), "--out", str(out)]) == 2
    (tmp_path / "a_file").write_text("")
    assert main(["report", str(good), "--out", str(tmp_path / "a_file" / "r"), "--quiet"]) == 2
    assert "--out" in capsys.readouterr().err


def test_interrupt_keeps_the_previous_report(plant_report, tmp_path, monkeypatch):
    src, arm, _ = plant_report
    out = tmp_path / "r"
    shutil.copytree(src / "reports", out)
    shutil.copytree(src / "cache", tmp_path / "c")
    before = (out / "coarse" / "index.html").read_bytes()

    import flexctl.report.pipeline as pipeline

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(pipeline, "render_page", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_report([arm], out, cache_dir=tmp_path / "c", quiet=True)
    assert (out / "coarse" / "index.html").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["coarse", "index.html", "summary.json"]


# --------------------------------------------------------------------------- a controller design
@pytest.mark.slow
def test_controller_design_report_matches_the_harness(tmp_path):
    """Coarse-arm LQG design through every stage: the requirements table and the verdict are the
    harness's own checks, the exit code follows them, summary.json holds the design's row."""
    from test_browser import coarse_lqg_design

    import flexctl.report.stages as stages
    from flexctl.design import load_design

    mp = pytest.MonkeyPatch()
    mp.setattr(stages, "CONVERGENCE_ELEMENTS", (5, 10, 20))
    mp.setattr(stages, "CONVERGENCE_PULSE_ELEMENTS", (10,))
    try:
        path = coarse_lqg_design(tmp_path)
        code = run_report([path], tmp_path / "r", cache_dir=tmp_path / "c", quiet=True)
        first = (tmp_path / "r" / "lqg_coarse" / "index.html").read_text()
        # deterministic: a second run from scratch (no cache) gives the same page but for its wall times
        run_report([path], tmp_path / "r2", cache=False, quiet=True)
        assert _strip_run((tmp_path / "r2" / "lqg_coarse" / "index.html").read_text()) == _strip_run(first)
    finally:
        mp.undo()
    m = json.loads((tmp_path / "r" / "lqg_coarse" / "metrics.json").read_text())
    sec = m["sections"]
    for k in ("plant", "convergence", "reduction", "synthesis", "verification", "requirements"):
        assert sec[k]["status"] in ("ok", "pass", "fail"), (k, sec[k]["metrics"])
    spec = load_design(path)
    from flexctl.pipeline import synthesize, verify_design
    ctrl = synthesize(spec, cache=CACHE)
    ref = verify_design(spec, ctrl, cache=CACHE)
    checks = {c["key"]: c for c in sec["requirements"]["metrics"]["checks"]}
    for plant, res in ref.items():
        for c in res.checks:
            got = checks[c["name"]]
            assert got["passed"][plant] == c["passed"]
            if c["value"] is None:
                assert got["measured"][plant] is None
            else:
                assert got["measured"][plant] == pytest.approx(c["value"], rel=1e-9, abs=1e-15)
    all_pass = all(r.passed for r in ref.values()) and \
        sec["plant"]["status"] == "pass" and sec["convergence"]["status"] == "pass"
    assert (m["status"] == "pass") == all_pass and code == (0 if all_pass else 1)
    # the 10-element arm misses the 0.5 % frequency tolerance and the convergence criterion: flagged
    assert sec["plant"]["status"] == "fail" and sec["convergence"]["status"] == "fail"
    row = json.loads((tmp_path / "r" / "summary.json").read_text())["designs"][0]
    assert row["name"] == "lqg_coarse" and row["controller"] == "lqg"
    nl = ref["nonlinear"].metrics
    if nl["residual_vibration_m"] is not None:
        assert row["residual_vibration_mm"] == pytest.approx(1e3 * nl["residual_vibration_m"], rel=1e-12)


def test_default_discovery(tmp_path):
    from flexctl.report.designs import resolve_inputs

    d = tmp_path / "designs"
    d.mkdir()
    with pytest.raises(DesignError, match="at least one"):
        resolve_inputs(None, d)
    _arm_file(d, "arm_b")
    _arm_file(d, "_scratch")
    _arm_file(d, "arm_a")
    # no controller design here: every arm file, scratch copies left out, in name order
    assert [i.name for i in resolve_inputs(None, d)] == ["arm_a", "arm_b"]
    # controller designs are preferred when present (the repository's own designs folder)
    inputs = resolve_inputs(None, ROOT / "designs")
    assert inputs and all(i.spec is not None or i.unavailable for i in inputs)
    assert "lqg" in [i.name for i in inputs]


def test_requirements_verdicts_from_harness_checks():
    """A requirement passes only when it passes on every plant; a plant whose run failed leaves
    it unproven (not passed), and one failure anywhere fails it."""
    from types import SimpleNamespace

    from flexctl.report.sections.verification import section_requirements_from

    def res(**values):
        return SimpleNamespace(checks=[{"name": k, "value": v, "limit": 0.5, "unit": "mm", "passed": v <= 0.5}
                                       for k, v in values.items()])
    req = SimpleNamespace(residual_vibration_mm=0.5, settling_time=None, min_damping=None,
                          max_torque_fraction=None, max_tip_error_mm=None, residual_window=(0.5, 1.0))
    spec = SimpleNamespace(requirements=req)
    all_ok = {p: res(residual_vibration_mm=0.1) for p in ("reduced", "linear", "nonlinear")}
    s = section_requirements_from(all_ok, spec)
    assert s.status == "pass" and s.metrics["met"] == 1 and s.metrics["total"] == 1
    one_bad = dict(all_ok, nonlinear=res(residual_vibration_mm=0.7))
    s = section_requirements_from(one_bad, spec)
    assert s.status == "fail" and s.metrics["checks"][0]["measured"]["nonlinear"] == 0.7
    (table,) = s.tables
    assert table.id == "requirements" and table.rows[0][-1] is False
    missing_plant = {p: all_ok[p] for p in ("reduced", "linear")}
    s = section_requirements_from(missing_plant, spec, errors={"nonlinear": "LinAlgError: singular"})
    assert s.status == "missing" and s.metrics["checks"][0]["verdict"] is None
