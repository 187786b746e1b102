"""A generated report renders in headless Chromium as a reader sees it: the page opens with the
verdict block (verdict word, requirements table, key figure), every image decodes
(naturalWidth > 0), no element sticks out past the page width, and the page fetches nothing
(every host name unresolvable, and the browser's resource timing lists no request).  The report
is that of the default LQG design on a coarse (10-element) arm, which runs every stage in
seconds."""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

#: viewport width of the check (px): narrower than the page's 1100 px column
WIDTH = 1000

#: written into a copy of the page: what the browser measured, as attributes of <body>
PROBE = """<script>
window.addEventListener('load', function () { setTimeout(function () {
  var b = document.body, vw = document.documentElement.clientWidth, imgs = document.images, ok = 0, bad = [];
  for (var i = 0; i < imgs.length; i++) { if (imgs[i].complete && imgs[i].naturalWidth > 0) ok++; }
  var all = b.getElementsByTagName('*');
  for (var j = 0; j < all.length; j++) {
    var el = all[j], r = el.getBoundingClientRect();
    if (r.width === 0 || r.right <= vw + 1) continue;
    var clipped = false;
    for (var a = el.parentElement; a && a !== b; a = a.parentElement) {
      var ox = getComputedStyle(a).overflowX;
      if (ox === 'auto' || ox === 'scroll' || ox === 'hidden') { clipped = true; break; }
    }
    if (!clipped) bad.push(el.tagName + (el.id ? '#' + el.id : '') + ':' + Math.round(r.right));
  }
  var fetched = performance.getEntriesByType('resource').map(function (e) { return e.name; })
    .filter(function (n) { return n.indexOf('data:') !== 0; });
  b.setAttribute('data-probe-images', ok + '/' + imgs.length);
  b.setAttribute('data-probe-overflow', bad.slice(0, 10).join(' ') || 'none');
  b.setAttribute('data-probe-scroll-width', document.documentElement.scrollWidth + '/' + vw);
  b.setAttribute('data-probe-requests', fetched.length + ':' + fetched.slice(0, 5).join(' '));
}, 0); });
</script>"""


def coarse_lqg_design(folder: Path) -> Path:
    """designs/lqg.toml on the seed arm with 10 elements per link, without its declared outcome (a
    different design: its verdict is its own), written in ``folder``."""
    arm = (ROOT / "designs" / "seed_arm.toml").read_text()
    arm = re.sub(r"^elements_per_link = .*$", "elements_per_link = 10", arm, flags=re.M)
    (folder / "coarse_arm.toml").write_text(arm)
    design = (ROOT / "designs" / "lqg.toml").read_text()
    design = re.sub(r'^plant = .*$', 'plant = "coarse_arm.toml"', design, flags=re.M)
    design = re.sub(r'^name = .*$', 'name = "lqg_coarse"', design, count=1, flags=re.M)
    design = re.sub(r"^(expected|reason) = .*\n", "", design, flags=re.M)     # lqg.toml's own declaration
    p = folder / "lqg_coarse.toml"
    p.write_text(design)
    return p


def _dump_dom(page: Path, profile: Path) -> str:
    """The DOM after load of a copy of ``page`` with :data:`PROBE` added."""
    probed = page.with_name(page.stem + ".probe.html")
    probed.write_text(page.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-dev-shm-usage", f"--user-data-dir={profile}", "--host-resolver-rules=MAP * ~NOTFOUND",
           f"--window-size={WIDTH},900", "--hide-scrollbars", "--virtual-time-budget=20000", "--dump-dom",
           probed.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    probed.unlink()
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def _probe(dom: str, name: str) -> str:
    m = re.search(rf'data-probe-{name}="([^"]*)"', dom)
    assert m, f"the probe did not run (no data-probe-{name})"
    return m.group(1)


def _check_page(dom: str, n_img: int) -> None:
    loaded = re.search(r'data-figures-loaded="(\d+)/(\d+)"', dom)
    assert loaded, "the page's load handler did not run"
    assert loaded.group(1) == loaded.group(2) == str(n_img)        # every image decoded
    assert _probe(dom, "images") == f"{n_img}/{n_img}"
    assert _probe(dom, "overflow") == "none"
    width, view = map(int, _probe(dom, "scroll-width").split("/"))
    assert width <= view
    assert _probe(dom, "requests") == "0:"


@pytest.mark.slow
def test_report_renders_in_headless_chromium(tmp_path, monkeypatch):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    import flexctl.report.stages as stages
    from flexctl.report import run_report

    monkeypatch.setattr(stages, "CONVERGENCE_ELEMENTS", (5, 10, 20))
    monkeypatch.setattr(stages, "CONVERGENCE_PULSE_ELEMENTS", (10,))
    out = tmp_path / "reports"
    run_report([coarse_lqg_design(tmp_path)], out, cache_dir=tmp_path / "cache", quiet=True)
    page = out / "lqg_coarse" / "index.html"
    text = page.read_text(encoding="utf-8")
    n_img = text.count("<img ")
    # key figure, arm filmstrip and animation, poles, margins, plant, convergence, reduction, responses
    assert n_img >= 12
    assert 'src="data:image/gif;base64,' in text                    # the animation is embedded
    # nothing to fetch: every image inline; links only to this page or to files beside it
    assert all(src.startswith("data:") for src in re.findall(r'src="([^"]*)"', text))
    assert not [h for h in re.findall(r'href="([^"]*)"', text) if re.match(r"[a-zA-Z][\w+.-]*:|//", h)]
    dom = _dump_dom(page, tmp_path / "profile")
    _check_page(dom, n_img)
    # the verdict block opens the page: verdict word, requirements table, key figure
    verdict = re.search(r'<section id="verdict"[^>]*data-status="(\w+)"[^>]*>(.*?)</section>', dom, flags=re.S)
    assert verdict, "no verdict block in the rendered page"
    assert dom.index('id="verdict"') < dom.index('<nav id="contents"') < dom.index('<section id="verification"')
    status, block = verdict.groups()
    assert status in ("pass", "fail") and re.search(r'class="word">(PASS|FAIL)<', block)
    table = re.search(r'<table id="requirements">(.*?)</table>', block, flags=re.S)
    assert table, "no requirements table in the verdict block"
    assert "residual window" in table.group(1) and table.group(1).count("<tr>") >= 5
    assert 'id="fig-key-response"' in block
    # long tables are collapsed under a summary line
    assert re.search(r'<details class="table"><summary>[^<]+', dom)
    overview = out / "index.html"
    over_text = overview.read_text(encoding="utf-8")
    odom = _dump_dom(overview, tmp_path / "profile2")
    _check_page(odom, over_text.count("<img "))
    assert 'href="lqg_coarse/index.html"' in odom and '<table id="designs">' in odom
    assert 'id="fig-overlay"' in odom and 'id="fig-limits"' in odom
    assert re.search(r"reports run \d{4}-\d\d-\d\d \d\d:\d\d", odom)
