"""``flexctl reduce``: JSON keys, figures, one-line user errors (exit 2), design files."""
import json
from pathlib import Path

import pytest

from flexctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SEED = str(ROOT / "designs" / "seed_arm.toml")


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_modal_json(capsys):
    out = _json(capsys, ["reduce", SEED, "--elements", "8", "--json"])
    assert out["method"] == "modal" and out["order"] == 12 and out["kept_modes"] == [0, 1, 2, 3, 4, 5]
    assert out["full_states"] == 2 * (4 * 9 - 2)
    for key in ("hinf_error", "band_error", "hinf_error_rel", "band_error_rel", "ranking"):
        assert key in out
    assert 0 < out["band_error"] < out["hinf_error"]


def test_balanced_json_has_bound_and_hsv(capsys):
    out = _json(capsys, ["reduce", SEED, "--elements", "8", "--method", "balanced", "--order", "10", "--json"])
    assert out["order"] == 10 and len(out["hsv"]) == 2 * (4 * 9 - 2 - 2)
    assert out["hinf_error"] <= out["hinf_bound"]
    assert out["hinf_bound"] == pytest.approx(2 * sum(out["hsv"][6:]), rel=1e-12)


def test_band_method_compares_plain(capsys, tmp_path):
    out = _json(capsys, ["reduce", SEED, "--elements", "8", "--method", "balanced-band", "--json",
                         "--out", str(tmp_path)])
    assert out["hinf_bound"] is None
    assert out["band_error"] < out["plain_balanced"]["band_error"]
    names = sorted(Path(p).name for p in out["figures"])
    assert names == ["fig07_single_modes.png", "fig08_six_mode.png", "fig09_k_modes.png", "fig10_pulse.png",
                     "hsv.png"]
    assert json.loads((tmp_path / "reduction.json").read_text())["method"] == "balanced-band"


def test_text_output(capsys):
    assert main(["reduce", SEED, "--elements", "6", "--static-correction", "--outputs", "tip_deflection,strain1"]) == 0
    text = capsys.readouterr().out
    assert "modal reduction" in text and "static correction" in text and "certified" in text


@pytest.mark.parametrize("argv, needle", [
    (["--method", "balanced", "--modes", "4"], "--modes"),
    (["--order", "12"], "--order"),
    (["--method", "balanced", "--order", "2000"], "--order"),     # below 4: argparse (test_reliability)
    (["--modes", "999"], "'--modes'"),                            # the option, not reduce_model's n_modes
    (["--method", "balanced", "--ranking", "hinf"], "--ranking"),
])
def test_user_errors_one_line_exit_2(capsys, argv, needle):
    assert main(["reduce", SEED, "--elements", "4", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reduce", SEED, "--outputs", "elbow"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["reduce", SEED, "--band-hz", "50,10"])
    assert exc.value.code == 2


def test_missing_file_exit_2(capsys, tmp_path):
    assert main(["reduce", str(tmp_path / "nope.toml")]) == 2


@pytest.mark.slow
def test_controller_design_file_gives_defaults(capsys):
    path = ROOT / "designs" / "lqg.toml"
    out = _json(capsys, ["reduce", str(path), "--json"])
    from flexctl.design import load_design
    from flexctl.spec import design_outputs

    spec = load_design(path)
    assert out["method"] == spec.reduction.method and out["outputs"] == list(design_outputs(spec))
