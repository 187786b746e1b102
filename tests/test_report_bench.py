"""``flexctl bench``: runs every bench_*.py, collects their JSON with the machine description."""
import json
import textwrap

import pytest

from flexctl.cli import main
from flexctl.cli.bench import parse_output


def test_parse_output_takes_the_final_object():
    assert parse_output('{"a": 1}\n') == {"a": 1}
    assert parse_output('warming up\n{\n  "a": {"b": 2}\n}\n') == {"a": {"b": 2}}
    with pytest.raises(ValueError):
        parse_output("no json here")


def test_bench_collects_results_and_failures(tmp_path, capsys):
    d = tmp_path / "benchmarks"
    d.mkdir()
    (d / "bench_good.py").write_text(textwrap.dedent("""
        import json, sys
        quick = "--quick" in sys.argv
        print("log line")
        print(json.dumps({"benchmark": "good", "quick": quick, "case": {"speedup": 12.5, "meets_target": True}},
                         indent=2))
    """))
    (d / "bench_bad.py").write_text("import sys\nsys.exit('peer not installed')\n")
    (d / "notabench.py").write_text("raise SystemExit(3)\n")
    out = tmp_path / "r" / "benchmarks.json"
    code = main(["bench", "--dir", str(d), "--out", str(out), "--quick"])
    assert code == 1                                   # one benchmark failed
    got = json.loads(out.read_text())
    assert got["quick"] is True and set(got["benchmarks"]) == {"good", "bad"}
    good, bad = got["benchmarks"]["good"], got["benchmarks"]["bad"]
    assert good["ok"] and good["result"]["quick"] is True and good["result"]["case"]["speedup"] == 12.5
    assert not bad["ok"] and "peer not installed" in bad["error"] and bad["exit_code"] == 1
    m = got["machine"]
    assert m["logical_cpus"] >= 1 and m["software"]["numpy"] and m["software"]["flexctl"]
    table = (tmp_path / "r" / "benchmarks.md").read_text()
    assert "| good | case.speedup | 12.5 |" in table and "| bad | failed |" in table
    assert main(["bench", "--dir", str(d), "--out", str(out), "--only", "good"]) == 0
    assert set(json.loads(out.read_text())["benchmarks"]) == {"good"}
    assert main(["bench", "--dir", str(d), "--only", "nope"]) == 2
    assert "--only" in capsys.readouterr().err
    # a folder without benchmarks names the folder, not an empty list of --only choices
    empty = tmp_path / "none"
    empty.mkdir()
    assert main(["bench", "--dir", str(empty), "--only", "sweep"]) == 2
    err = capsys.readouterr().err.strip()
    assert "'--dir'" in err and str(empty) in err and "bench_*.py" in err and len(err.splitlines()) == 1
