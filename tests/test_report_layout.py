"""The report's layout and the numbers it derives for display: the verdict-first page, collapsed
tables, the requirement cells, modes in Hz and damping with aliasing, continuous equivalents of
discrete poles, the git commit read without git, the index page's comparison of designs."""
import json
import math
import re
import subprocess
from pathlib import Path


import numpy as np
import pytest

from flexctl.report import Figure, Paragraph, Section, Table
from flexctl.report._section import COLLAPSE_ROWS, Cell
from flexctl.report.figures import continuous_equivalent, mode_map_sets
from flexctl.report.html import format_cell, page_order, render_page
from flexctl.report.sections.requirements import failed_text, measured_cell, with_robust_fractions
from flexctl.report.sections.verification import modes_table
from flexctl._versions import git_commit
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

PNG = b"\x89PNG\r\n\x1a\n"


def _png():
    from flexctl.report._mpl import figure, to_png

    with figure(width=2, height=1) as (fig, ax):
        ax.plot([0, 1], [0, 1])
        return to_png(fig)


def test_page_opens_with_verdict_requirements_and_key_figure():
    req = Section("requirements", "Requirements", "fail", (), {"checks": []},
                  lead=(Paragraph("window"), Table(("requirement", "value"), (("a", 1.0),), id="requirements")))
    ver = Section("verification", "Verification", "fail", (Paragraph("body"),),
                  lead=(Figure("key-response", PNG + b"k", "key"),))
    plant = Section("plant", "Plant", "pass", (Table(("k", "v"), tuple((i, float(i)) for i in range(30)),
                                                     "Parameters", "plant-parameters"),))
    inputs = Section("inputs", "Inputs", "ok", (Paragraph("files"),))
    extra = Section("export", "Export", "ok", (Paragraph("bundle"),))
    page = render_page("d", "fail", "Fails: x.", [inputs, plant, extra, req, ver])
    # order: verdict block (word, sentence, requirements table, key figure), contents, then results first
    v0, v1 = page.index('<section id="verdict"'), page.index("</section>", page.index('<section id="verdict"'))
    block = page[v0:v1]
    assert 'class="word">FAIL<' in block and "Fails: x." in block
    assert block.index('<table id="requirements">') < block.index('id="fig-key-response"')
    order = [m for m in re.findall(r'<section id="([\w-]+)"', page)]
    assert order == ["verdict", "verification", "export", "plant", "inputs"]   # requirements: no body left
    assert page.index('<nav id="contents"') < page.index('<section id="verification"')
    toc = re.search(r'<nav id="contents">(.*?)</nav>', page, flags=re.S).group(1)
    assert re.findall(r'href="#([\w-]+)"', toc) == ["verification", "export", "plant", "inputs"]
    # a table longer than COLLAPSE_ROWS is collapsed under its summary line; the short one is not
    assert re.search(r'<details class="table"><summary>Parameters <span class="muted">\(30 rows', page)
    assert '<details class="table"><summary>window' not in page
    assert [s.key for s in page_order([inputs, extra, ver])] == ["verification", "export", "inputs"]


def test_cells_and_collapse_rules():
    assert format_cell(Cell(None, "never settled", "never")) == ("never settled", "never")
    t = Table(("a", "b"), tuple((i, Cell(None, "x")) for i in range(COLLAPSE_ROWS)))
    assert not t.collapsed and t.export_rows()[0] == [0, None]
    assert Table(("a",), tuple((i,) for i in range(COLLAPSE_ROWS + 1))).collapsed
    assert not Table(("a",), tuple((i,) for i in range(40)), collapse=False).collapsed


def test_requirement_cells_tell_never_settled_from_a_number_above_the_limit():
    never = measured_cell("settling_time", None, False)
    above = measured_cell("settling_time", 1.856, False)
    ok = measured_cell("settling_time", 0.884, True)
    assert (never.value, never.text, never.cls) == (None, "never settled", "never")
    assert (above.value, above.text, above.cls) == (1.856, "1.856", "num fail")
    assert ok.cls == "num pass" and measured_cell("residual_vibration_mm", None, None).text == "\u2014"
    c = {"key": "settling_time", "unit": "s", "limit": 1.0, "measured": {"reduced": 0.9, "nonlinear": None},
         "passed": {"reduced": True, "nonlinear": False}}
    assert failed_text(c) == "settling time never settled on the full nonlinear plant (limit <= 1 s)"
    c = {"key": "min_damping", "unit": "1", "limit": 0.001, "measured": {"linear": 0.0005},
         "passed": {"linear": False}}
    assert failed_text(c) == "least closed-loop damping 0.0005 on the full linear plant (limit >= 0.001)"
    # a value that misses its limit by less than the shown digits is not printed as the limit
    c["measured"]["linear"] = 0.00099999999
    assert failed_text(c) == "least closed-loop damping 0.00099999999 on the full linear plant (limit >= 0.001)"
    assert measured_cell("min_damping", 0.00099999999, False, limit=0.001).text == "0.00099999999"
    assert measured_cell("min_damping", 0.001, True, limit=0.001).text == "0.001"
    assert measured_cell("residual_vibration_mm", 0.50004, False, limit=0.5).text == "0.50004"
    # the tuner's binding line reads the same way
    from flexctl.cli.tune import _fmt_value
    assert _fmt_value({"check": "min_damping", "value": 0.00099999, "limit": 0.001, "unit": "1"}) == \
        "min_damping = 0.00099999 (limit 0.001)"
    assert _fmt_value({"check": "residual_vibration_mm", "value": 0.8294, "limit": 0.5, "unit": "mm"}) == \
        "residual_vibration_mm = 0.8294 mm (limit 0.5)"


def test_robust_pass_fraction_joins_the_requirements_table():
    table = Table(("requirement", "result"), (("residual", True), ("settling", False)), id="requirements")
    req = Section("requirements", "Requirements", "fail", (), {"checks": [{"key": "residual_vibration_mm"},
                                                                        {"key": "settling_time"}]},
                  lead=(table,))
    scen = Section("scenarios", "Scenarios", "ok", (), {"requirements": {
        "residual_vibration_mm": {"linear": 0.9, "nonlinear": 0.75}, "settling_time": {"linear": 0.5}}})
    out = with_robust_fractions([req, scen])
    (t,) = out[0].tables
    assert t.columns[-1].startswith("robust pass fraction") and [r[-1] for r in t.rows] == [0.75, 0.5]
    assert with_robust_fractions([req])[0] is req                     # no scenarios: unchanged


def test_modes_table_in_hz_and_damping_with_aliased_modes_flagged():
    dt = 0.001
    f_high = 3998.307539064926                    # a plant mode above the 500 Hz Nyquist frequency
    least = [{"origin": "plant mode 50", "frequency_hz": f_high, "damping": 0.00198, "s_real": -49.8,
              "s_imag": 2 * np.pi * f_high, "abs_z": 0.95},
             {"origin": "plant mode 8", "frequency_hz": 116.89, "damping": 0.00183, "s_real": -1.34,
              "s_imag": 2 * np.pi * 116.89, "abs_z": 0.9987}]
    cl = {"least_damped": least, "plant_states": 404, "controller_states": 22, "spectral_radius": 0.9999,
          "stable": True}
    par, table = modes_table(cl, dt)
    assert [r[0] for r in table.rows] == ["plant mode 8", "plant mode 50"]          # sorted by damping
    flag = table.rows[1][-1]
    alias = abs(f_high - round(f_high * dt) / dt)                 # 3998.3 Hz folds to 1.69 Hz at 1 kHz
    assert flag.value is True and f"{alias:.4g} Hz" in flag.text and "500 Hz Nyquist" in flag.text
    assert table.rows[0][-1].value is False
    assert "branch of the plant mode" in par.text


def test_continuous_equivalent_of_discrete_poles():
    dt = 0.001
    s = np.array([-2.0 + 2 * np.pi * 40j, -50.0 + 0j, -1.0 - 2 * np.pi * 100j])
    z = np.exp(s * dt)
    assert np.allclose(continuous_equivalent(z, dt), s, rtol=1e-12)
    assert np.array_equal(continuous_equivalent(s, None), s)
    (f, zeta), = mode_map_sets({"p": z}, dt).values()                 # one per conjugate pair: Im s >= 0
    assert f == pytest.approx([abs(s[0]) / (2 * np.pi), 50.0 / (2 * np.pi)])
    assert zeta == pytest.approx([2.0 / abs(s[0]), 1.0])


def test_deadbeat_poles_are_named_not_shown_as_a_frequency():
    """A discrete pole at z = 0 (an MPC's deadbeat modes) has no s = ln(z)/dt: the mode map leaves it
    out and the pole table names how many there are instead of a row near 1e-300's logarithm."""
    from flexctl.report.sections.synthesis import _pole_table

    dt = 0.001
    s = -2.0 + 2 * np.pi * 40j
    z = np.array([np.exp(s * dt), np.exp(np.conj(s) * dt), 0.0, 0.0, 0.5])
    (f, zeta), = mode_map_sets({"p": z}, dt).values()
    assert f == pytest.approx([abs(s) / (2 * np.pi), np.log(2.0) / dt / (2 * np.pi)])
    table = _pole_table({"closed_loop": z}, dt)
    assert [r[1] for r in table.rows] == pytest.approx([abs(s) / (2 * np.pi), np.log(2.0) / dt / (2 * np.pi)])
    assert "not listed: 2 poles at z = 0 (deadbeat" in table.caption
    assert "deadbeat" not in _pole_table({"closed_loop": z[[0, 1, 4]]}, dt).caption


def test_git_commit_from_the_repository_files_when_git_cannot_run(tmp_path, monkeypatch):
    sha = "0123456789abcdef0123456789abcdef01234567"
    git = tmp_path / "clone" / ".git"
    (git / "refs" / "heads").mkdir(parents=True)
    (git / "HEAD").write_text("ref: refs/heads/main\n")
    (git / "refs" / "heads" / "main").write_text(sha + "\n")
    monkeypatch.setenv("PATH", str(tmp_path / "no-git-here"))
    assert git_commit(tmp_path / "clone") == sha[:12]
    (git / "refs" / "heads" / "main").unlink()
    (git / "packed-refs").write_text(f"# pack-refs with: peeled\n{sha} refs/heads/main\n")
    assert git_commit(tmp_path / "clone") == sha[:12]
    assert git_commit(tmp_path) is None


def test_git_commit_of_this_checkout_matches_git():
    from flexctl._versions import SOURCE_ROOT

    try:
        head = subprocess.run(["git", "-C", str(SOURCE_ROOT), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=60)
    except OSError:
        pytest.skip("git is not installed")
    if head.returncode != 0:
        pytest.skip("flexctl is not run from a git checkout here")
    assert git_commit().split("-")[0] == head.stdout.strip()[:12]


def test_index_page_compares_designs(tmp_path):
    from flexctl.report.summary import write_summary

    t = np.linspace(0.0, 2.0, 201)
    for name, settling, passed in (("a", 0.9, True), ("b", None, False)):
        d = tmp_path / name
        d.mkdir()
        checks = [{"key": "settling_time", "limit": 1.0, "unit": "s", "measured": {"nonlinear": settling},
                   "passed": {"nonlinear": passed}, "verdict": passed},
                  {"key": "residual_vibration_mm", "limit": 0.5, "unit": "mm", "measured": {"nonlinear": 0.2},
                   "passed": {"nonlinear": True}, "verdict": True}]
        m = {"design": name, "status": "pass" if passed else "fail", "verdict": "Fails: a long sentence.",
             "summary": {"controller": "lqg", "settling_time_s": settling, "residual_vibration_mm": 0.2},
             "sections": {"requirements": {"metrics": {"checks": checks}},
                          "run": {"metrics": {"date_utc": "2026-12-17 05:00"}},
                          "inputs": {"metrics": {"git_commit": "0123456789ab"}}}}
        (d / "metrics.json").write_text(json.dumps(m))
        (d / "series.json").write_text(json.dumps({"t": t.tolist(), "tip_deflection_mm": np.sin(t).tolist(),
                                                   "tip_error_mm": np.cos(t).tolist(),
                                                   "residual_window_s": [1.5, 2.0]}))
    rows = write_summary(tmp_path)
    page = (tmp_path / "index.html").read_text()
    assert [r["name"] for r in rows] == ["a", "b"] and rows[1]["settling_time_s"] is None   # JSON keeps null
    assert "reports run 2026-12-17 05:00; flexctl commit 0123456789ab." in page
    assert '<td class="never">never settled</td>' in page and '<td class="num pass">0.9</td>' in page
    assert 'href="b/index.html#verdict">FAIL</a>' in page and "Fails: a long sentence." not in \
        re.sub(r'title="[^"]*"', "", page)                              # the sentence only as the tooltip
    assert 'id="fig-overlay"' in page and 'id="fig-limits"' in page
    assert all(src.startswith("data:image/png;base64,") for src in re.findall(r'src="([^"]+)"', page))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["designs"][0]["run_date"] == "2026-12-17 05:00"


def test_filmstrip_exaggeration_is_a_round_factor():
    from flexctl.report.figures_arm import _nice_factor

    assert [_nice_factor(x) for x in (0.3, 1.0, 3.7, 19.9, 20.0, 740.0)] == [1.0, 1.0, 2.0, 10.0, 20.0, 500.0]
    assert _nice_factor(math.inf) == 1.0


def test_verdict_word_for_each_status():
    for status, word in (("pass", "PASS"), ("fail", "FAIL"), ("incomplete", "NOT VERIFIED"), ("error", "ERROR")):
        page = render_page("d", status, "s", [])
        assert f'data-status="{status}"' in page and f'class="word">{word}<' in page


def test_figures_are_deterministic_png():
    a, b = _png(), _png()
    assert a == b and a.startswith(PNG)





def test_arm_pictures_are_drawn_from_the_verified_runs_node_positions(tmp_path):
    """The nonlinear verification keeps node positions a few hundred times in the run; they are
    the run's own: the tip node is the recorded tip position at every snapshot, the first node of
    link 1 sits at the joint, and the frames the pictures use are spread over the run."""
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.report.figures_arm import ANIMATION_FRAMES, FILMSTRIP_FRAMES, arm_motion
    from flexctl.verification import verify
    from flexctl.verification.harness import NODE_SNAPSHOTS

    root = Path(__file__).resolve().parents[1]
    arm = (root / "designs" / "seed_arm.toml").read_text()
    (tmp_path / "arm.toml").write_text(re.sub(r"^elements_per_link = .*$", "elements_per_link = 4", arm, flags=re.M))
    design = (root / "designs" / "lqg.toml").read_text().replace('plant = "seed_arm.toml"', 'plant = "arm.toml"')
    design = re.sub(r"^hold = .*$", "hold = 0.2", design, flags=re.M)
    design = re.sub(r"^residual_window = .*$", "residual_window = [0.1, 0.2]", design, flags=re.M)
    (tmp_path / "d.toml").write_text(design)
    spec = load_design(tmp_path / "d.toml")
    red = reduce_for(spec, CACHE)
    r = verify(spec, synthesize(spec, red, CACHE), "nonlinear", reduced=red)
    n = r.t.size
    assert r.node_sample[0] == 0 and r.node_sample[-1] == n - 1
    assert NODE_SNAPSHOTS <= r.node_sample.size <= NODE_SNAPSHOTS + 2
    assert r.nodes.shape == (r.node_sample.size, 2, 5, 2) == r.nodes_rigid.shape
    np.testing.assert_allclose(r.nodes[:, 1, -1], r.tip_xy[r.node_sample], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.nodes[:, 0, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(r.nodes_rigid[:, 0, -1], r.nodes_rigid[:, 1, 0], atol=1e-12)
    m = arm_motion(spec, r)
    assert m.t.size >= ANIMATION_FRAMES and m.filmstrip.size == FILMSTRIP_FRAMES
    assert m.t[0] == 0.0 and m.t[-1] == pytest.approx(r.t[-1])
    t_last = min(r.t[-1], 1.4 * spec.maneuver.duration)     # the motion and the first part of the hold
    assert m.t[m.filmstrip[-1]] == pytest.approx(t_last, abs=r.t[-1] / NODE_SNAPSHOTS)
