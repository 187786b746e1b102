"""Controller design files: loading, SI conversion, and every user error as a DesignError."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from flexctl.design import load_design
from flexctl.exceptions import DesignError

ROOT = Path(__file__).resolve().parents[1]
LQG = ROOT / "designs" / "lqg.toml"


def test_default_lqg_design_loads_in_si():
    spec = load_design(LQG)
    assert spec.controller == "lqg"
    assert spec.maneuver.theta1 == pytest.approx((0.0, math.pi / 2), abs=1e-15)   # degrees -> rad
    assert spec.maneuver.alpha == (0.0, 0.0)
    assert spec.maneuver.t_final == pytest.approx(2.0)
    assert spec.torque_limit == (1.0, 0.5)
    assert spec.requirements.residual_vibration_mm == 0.5
    assert spec.requirements.max_tip_error_mm is None                 # absent -> not checked
    assert spec.arm.elements_per_link == 50
    assert spec.measurements.outputs == ("theta1", "alpha", "tip_deflection")
    assert spec.controller_settings["rolloff_hz"] == 10.0
    assert spec.controller_settings["integral"] is False             # schema default filled in


def _write(tmp_path, text, name="d.toml"):
    (tmp_path / "seed_arm.toml").write_text((ROOT / "designs" / "seed_arm.toml").read_text())
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """
[design]
name = "t"
plant = "seed_arm.toml"
controller = "lqg"
"""


@pytest.mark.parametrize("extra, key", [
    ("[design]\nname='t'\nplant='seed_arm.toml'\ncontroller='pid'\n", "design.controller"),
    ("[design]\nname='t'\nplant='nope.toml'\ncontroller='lqg'\n", "design.plant"),
    ("[design]\nname='t'\nplant='seed_arm.toml'\ncontroller='lqg'\nsample_time=-1.0\n", "design.sample_time"),
    (BASE + "[maneuver]\ntheta1_deg=[0.0, 45.0, 90.0]\n", "maneuver.theta1_deg"),
    (BASE + "[maneuver]\nkind='spline'\n", "maneuver.kind"),
    (BASE + "[maneuver]\nkind='waypoints'\ntheta1_deg=[0.0,45.0,90.0]\ntheta2_deg=[0.0,0.0,0.0]\ntimes=[0.0,0.7]\n",
     "maneuver.times"),
    (BASE + "[measurements]\noutputs=['theta1','elbow']\n", "measurements.outputs"),
    (BASE + "[measurements]\noutputs=['theta1','tip']\nnoise_std=[1e-5,1e-5,1e-5]\n", "measurements.noise_std"),
    (BASE + "[measurements]\noutputs=['theta1','theta1']\n", "measurements.outputs"),
    (BASE + "[limits]\ntorque=[1.0, 0.0]\n", "limits.torque"),
    (BASE + "[requirements]\nresidual_window=[0.5, 3.0]\n", "requirements.residual_window"),
    (BASE + "[requirements]\nsettling_tme=0.8\n", "requirements.settling_tme"),
    (BASE + "[reduction]\nmethod='pod'\n", "reduction.method"),
    (BASE + "[lqg]\nq_tip=-1.0\n", "lqg.q_tip"),
    (BASE + "[lqg]\nvariant='hybrid'\n", "lqg.variant"),
    (BASE + "[lqg]\nrr=[1.0,1.0]\n", "lqg.rr"),
    (BASE + "[hinf]\ngamma=2.0\n", "hinf"),
    (BASE + "[maneuver]\nduration=nan\n", "maneuver.duration"),
    ("[design\n", "<syntax>"),
])
def test_errors_name_file_key_value_allowed(tmp_path, extra, key):
    p = _write(tmp_path, extra)
    with pytest.raises(DesignError) as info:
        load_design(p)
    err = info.value
    assert err.key == key
    assert err.file == str(p)
    assert err.allowed


def test_waypoints_and_relative_plant_path(tmp_path):
    p = _write(tmp_path, BASE + "[maneuver]\nkind='waypoints'\ntheta1_deg=[0.0,45.0,90.0]\n"
                                "theta2_deg=[0.0,10.0,0.0]\ntimes=[0.0,0.6,1.2]\nduration=1.2\n")
    spec = load_design(p)
    assert spec.maneuver.times == (0.0, 0.6, 1.2)
    assert spec.maneuver.alpha[1] == pytest.approx(math.radians(10.0))
    assert Path(spec.plant_file) == (tmp_path / "seed_arm.toml").resolve()


def test_missing_file_is_a_design_error(tmp_path):
    with pytest.raises(DesignError, match="file not found"):
        load_design(tmp_path / "absent.toml")


@pytest.mark.parametrize("cmd", ["design", "verify"])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, cmd):
    p = _write(tmp_path, BASE + "[lqg]\nq_tip=-1.0\n")
    proc = subprocess.run([sys.executable, "-m", "flexctl", cmd, str(p)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "lqg.q_tip" in lines[0] and "Traceback" not in proc.stderr


def test_cli_bad_plant_choice_exit_2():
    proc = subprocess.run([sys.executable, "-m", "flexctl", "verify", str(LQG), "--plant", "rigid"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_loading_a_design_imports_no_pipeline_step():
    """A fresh interpreter loads a design without synthesis, python-control or scipy.signal: the
    loader and the settings validate the controller table on their own."""
    code = ("import sys; from flexctl.design import load_design; load_design(sys.argv[1]); "
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in ('flexctl', 'control', 'scipy'))))")
    proc = subprocess.run([sys.executable, "-c", code, str(LQG)], capture_output=True, text=True, timeout=300,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    loaded = proc.stdout.split()
    assert "flexctl.design" in loaded and "flexctl.settings" in loaded        # the probe saw the loader
    forbidden = [m for m in loaded if m == "control" or m.startswith(("control.", "flexctl.synthesis", "scipy.signal"))]
    assert forbidden == []


def test_a_sample_time_too_long_for_the_kept_modes_is_found_where_the_plant_is_built(tmp_path):
    """The loader computes no modes; the pipeline's check (run by ``reduce_for`` and by every
    command that validates a design) names design.sample_time and the 10th mode's frequency."""
    from flexctl.pipeline import ModelCache, check_design, reduce_for
    from flexctl.plant import build_fe_model, modal_analysis

    p = _write(tmp_path, BASE + "sample_time = 0.005\n[reduction]\nmodes = 10\n")
    spec = load_design(p)                                       # loads: a pure loader
    f10 = float(modal_analysis(build_fe_model(spec.arm)).frequencies_hz[9])
    assert 0.5 / 0.005 < f10                                   # the 10th mode lies above the 100 Hz Nyquist
    for check in (lambda: check_design(spec, ModelCache()), lambda: reduce_for(spec, ModelCache())):
        with pytest.raises(DesignError) as info:
            check()
        err = info.value
        assert (err.file, err.key, err.value) == (str(p), "design.sample_time", 0.005)
        assert err.allowed == (f"must be below 1 / (2 f) = {0.5 / f10:.3g} s: the Nyquist frequency 100 Hz lies "
                               f"below the highest of the 10 kept modes (at least {f10:.4g} Hz)")
    check_design(load_design(LQG), ModelCache())               # the shipped design passes
    for cmd in (["design", str(p)], ["design", "--check", str(p)], ["reduce", str(p)], ["verify", str(p)],
                ["tune", str(p)], ["report", str(p), "--out", str(tmp_path / "out")]):
        proc = subprocess.run([sys.executable, "-m", "flexctl", *cmd], capture_output=True, text=True, timeout=300)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, (cmd, proc.stderr)
        assert "design.sample_time" in lines[0] and "highest of the 10 kept modes" in lines[0]
    assert not (tmp_path / "out").exists()                                 # the report stopped before writing
