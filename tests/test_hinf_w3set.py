"""The measured W3 over an uncertainty set (``[hinf] w3_plants = "uncertainty"``): the error envelope of
the scenario plants, what each error kind does with a payload, the refused combination, the report's
cache key, and the certificate and the measured small-gain number in the scenario section."""
from __future__ import annotations

import re
from pathlib import Path

import control
import numpy as np
import pytest

from flexctl.cli import main
from flexctl.design import load_design
from flexctl.pipeline import ModelCache, modal_for, reduce_for, synthesize
from flexctl.plant import full_plant
from flexctl.synthesis.hinf import (design_generalized_plant, error_envelope, measured_w3,
                                    robust_stability_index, uncertainty_plants)
from flexctl.uncertainty import UncertainParameter, UncertaintySpec, scenario_arm, scenario_set

ROOT = Path(__file__).resolve().parents[1]
CACHE = ModelCache()
OUTS = ("theta1", "alpha", "tip")
SCALE = np.array([3e-3, 3e-3, 1e-4])
#: a stiffness-only set: two vertices, link 1's E at -15 % and +15 %
STIFF = UncertaintySpec((UncertainParameter("link1_E_pct", -15.0, 15.0),), samples=0)
UNC_STIFF = """
[uncertainty]
samples = 0
map = [2, 2]
[uncertainty.link1_E_pct]
range = [-15.0, 15.0]
"""
UNC_PAYLOAD = """
[uncertainty]
samples = 0
map = [2, 2]
[uncertainty.payload_mass]
range = [0.0, 0.05]
known = true
"""


@pytest.fixture(scope="module")
def arm():
    from flexctl.params import load_arm

    return load_arm(ROOT / "designs" / "seed_arm.toml").with_(elements_per_link=6)


def _design(tmp_path: Path, unc: str, **hinf: str) -> Path:
    """designs/hinf_additive.toml on a 6-element arm, its [uncertainty] table replaced by ``unc``, the
    [hinf] keys ``hinf`` set (TOML text values)."""
    text = (ROOT / "designs" / "hinf_additive.toml").read_text()
    text = re.sub(r"(?ms)^\[uncertainty[\].].*?(?=^\[(?!uncertainty)|\Z)", "", text)
    text = re.sub(r"(?m)^robust_(stable|pass_fraction) = .*\n", "", text)
    for k, v in hinf.items():
        text, n = re.subn(rf"(?m)^{k} = .*$", f"{k} = {v}", text)
        if not n:
            text = text.replace("[hinf]\n", f"[hinf]\n{k} = {v}\n")
    arm_file = tmp_path / "arm.toml"
    arm_file.write_text(re.sub(r"(?m)^elements_per_link = .*$", "elements_per_link = 6",
                               (ROOT / "designs" / "seed_arm.toml").read_text()))
    text = text.replace('plant = "seed_arm.toml"', f'plant = "{arm_file}"')
    p = tmp_path / "d.toml"
    p.write_text(text + unc)
    return p


def _model(arm):
    """The six-mode design model of ``arm`` (SI outputs ``OUTS``) and the arm's modal model."""
    modal = modal_for(arm, CACHE)
    return full_plant(modal, OUTS, modes=range(6)), modal


def _errors_state_space(models, G, fhz, kind, scale=SCALE):
    """Each full plant's error against ``G`` (SI), in units of ``scale``, from its state-space form and
    python-control's response."""
    w = 2 * np.pi * fhz
    S = np.diag(1.0 / scale)
    Gr = np.einsum("ij,jkf->ikf", S, control.frequency_response(G, w).complex)
    out = []
    for m in models:
        Gf = np.einsum("ij,jkf->ikf", S, control.frequency_response(full_plant(m, OUTS), w).complex)
        E = np.moveaxis(Gf - Gr, -1, 0)
        if kind == "output":
            E = E @ np.linalg.pinv(np.moveaxis(Gr, -1, 0))
        out.append(np.linalg.norm(E, 2, axis=(1, 2)))
    return np.array(out)


# ----------------------------------------------------------------------------- the envelope
@pytest.mark.parametrize("kind", ["output", "additive"])
def test_the_fitted_error_is_the_max_of_the_per_plant_errors(arm, kind):
    G, modal = _model(arm)
    plants = tuple(modal_for(scenario_arm(arm, sc), CACHE) for sc in scenario_set(STIFF))
    fit = measured_w3(modal, G, OUTS, SCALE, from_hz=1.0, to_hz=2000.0, n_freq=300, kind=kind, plants=plants)
    fhz = fit.w / (2 * np.pi)
    for m in (modal, *plants):                       # every plant's modal frequencies in the band are grid points
        fm = m.frequencies_hz[(m.frequencies_hz > 1.0) & (m.frequencies_hz < 2000.0)]
        assert np.all(np.isin(fm, fhz))
    errs = _errors_state_space((modal, *plants), G, fhz, kind)
    np.testing.assert_allclose(fit.error, errs.max(axis=0), rtol=1e-7)
    assert np.all(fit.bound >= 1.1 * fit.error * (1 - 1e-12))
    # the scenario plants do set it: at the +15 % plant's first truncated mode its error is the envelope
    f6 = plants[1].frequencies_hz[6]
    i = int(np.flatnonzero(fhz == f6)[0])
    assert np.argmax(errs[:, i]) == 2 and errs[2, i] > 2 * errs[0, i]


def test_one_scenario_equal_to_the_nominal_arm_gives_the_nominal_w3(arm):
    G, modal = _model(arm)
    same = modal_for(arm.with_(), CACHE)             # an equal arm: the cache's model of it
    kw = dict(from_hz=1.0, to_hz=2000.0, n_freq=400, shape="plateau", band_hz=20.0, order=4, kind="additive")
    a, b = measured_w3(modal, G, OUTS, SCALE, **kw), measured_w3(modal, G, OUTS, SCALE, plants=(same,), **kw)
    for name in ("w", "error", "bound"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert (a.k, a.wz, a.wp, a.zeta) == (b.k, b.wz, b.wp, b.zeta)
    for M in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(a.system, M), getattr(b.system, M))
    s = load_design(ROOT / "designs" / "hinf_additive.toml").controller_settings
    hd_a = design_generalized_plant(G, OUTS, s, modal=modal)
    hd_b = design_generalized_plant(G, OUTS, s, modal=modal, plants=(same,))
    for M in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(hd_a.plant, M), getattr(hd_b.plant, M))


def test_the_envelope_at_a_truncated_mode_is_that_plants_resonance(arm):
    """Stiffness-only set, additive error: at the +15 % plant's first truncated mode the envelope is
    that plant's own error, and that is its resonant term sigma(S Omega_k f_k') / (2 zeta omega_k^2)
    (rank one: ||S Omega_k|| ||f_k||) within the other modes' share."""
    G, modal = _model(arm)
    plants = tuple(modal_for(scenario_arm(arm, sc), CACHE) for sc in scenario_set(STIFF))
    stiff = plants[1]
    k = 6                                           # the first truncated mode (2 rigid + 4 kept)
    f = np.array([stiff.frequencies_hz[k]])
    Gr = np.einsum("ij,jkf->ikf", np.diag(1 / SCALE), control.frequency_response(G, 2 * np.pi * f).complex)
    env, which = error_envelope((modal, *plants), OUTS, SCALE, f, Gr, "additive")
    own = _errors_state_space((stiff,), G, f, "additive")[0]
    assert which[0] == 2
    assert env[0] == pytest.approx(own[0], rel=1e-7)
    resonance = (np.linalg.norm(stiff.Omega(OUTS)[:, k] / SCALE) * np.linalg.norm(stiff.f[k])
                 / (2 * stiff.zeta * stiff.omega[k] ** 2))
    assert env[0] == pytest.approx(resonance, rel=0.02)


def test_a_payload_gives_an_additive_error_with_a_double_pole_at_dc(arm):
    """The additive error of a 50 g payload grows as 1/f^2 towards DC (the rigid-body inertia changed);
    its output multiplicative error, and a stiffness change's additive error, level off."""
    G, modal = _model(arm)
    pay = modal_for(arm.with_(payload_mass=0.05), CACHE)
    stiff = modal_for(scenario_arm(arm, scenario_set(STIFF)[1]), CACHE)
    f = np.array([0.001, 0.01])
    Gr = np.einsum("ij,jkf->ikf", np.diag(1 / SCALE), control.frequency_response(G, 2 * np.pi * f).complex)
    add, _ = error_envelope((pay,), OUTS, SCALE, f, Gr, "additive")
    out, _ = error_envelope((pay,), OUTS, SCALE, f, Gr, "output")
    add_stiff, _ = error_envelope((stiff,), OUTS, SCALE, f, Gr, "additive")
    assert add[0] / add[1] == pytest.approx(100.0, rel=1e-3)
    assert out[0] / out[1] == pytest.approx(1.0, rel=1e-3) and 0.05 < out[0] < 10
    assert add_stiff[0] / add_stiff[1] == pytest.approx(1.0, rel=1e-3)


# ----------------------------------------------------------------------------- the design file
def test_the_uncertainty_plants_are_the_scenario_arms(tmp_path):
    spec = load_design(_design(tmp_path, UNC_STIFF, w3_plants='"uncertainty"'))
    arms = []
    plants = uncertainty_plants(spec, spec.controller_settings, lambda a: arms.append(a) or CACHE.modal(a))
    assert arms == [scenario_arm(spec.arm, sc) for sc in scenario_set(spec.uncertainty)] and len(plants) == 2
    nominal = load_design(_design(tmp_path, UNC_STIFF))
    assert nominal.controller_settings["w3_plants"] == "nominal"
    assert uncertainty_plants(nominal, nominal.controller_settings, None) == ()


@pytest.mark.parametrize("unc, hinf, key, value, allowed", [
    (UNC_PAYLOAD, {"w3_plants": '"uncertainty"'}, "hinf.uncertainty", "'additive'",
     "'output' with w3_plants = 'uncertainty' and [uncertainty] varying payload_mass"),
    ("", {"w3_plants": '"uncertainty"'}, "hinf.w3_plants", "'uncertainty'",
     "'nominal' for a design without an [uncertainty] table"),
    (UNC_STIFF, {"w3_plants": '"envelope"'}, "hinf.w3_plants", "'envelope'", "nominal"),
])
def test_a_combination_that_cannot_be_certified_is_one_line_exit_2(tmp_path, capsys, unc, hinf, key, value, allowed):
    p = _design(tmp_path, unc, **hinf)
    assert main(["design", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(p) in err and f"'{key}'" in err and f"value {value}" in err and allowed in err, err


def test_the_synthesis_stage_key_follows_the_uncertainty_set(tmp_path):
    """The report's synthesis stage (its output and the cached controller) is keyed by a spec that holds
    [uncertainty]: changing the set changes both keys, for a design whose W3 reads it."""
    from flexctl.report import stages
    from flexctl.report.cache import Cache, input_hash
    from flexctl.report.designs import ReportInput

    cache = Cache(tmp_path / "cache")
    stage = next(st for st in stages.STAGES if st.key == "synthesis")
    keys = []
    for unc in (UNC_STIFF, UNC_STIFF.replace("[-15.0, 15.0]", "[-10.0, 15.0]"), UNC_STIFF.replace("samples = 0", "samples = 1")):
        p = _design(tmp_path, unc, w3_plants='"uncertainty"')
        spec = load_design(p)
        ctx = stages.Context(ReportInput(p, "d", spec.arm, spec), cache)
        assert ctx.spec_key()["uncertainty"] == spec.uncertainty
        keys.append((stages.stage_key(ctx, stage), input_hash("synthesis", ctx.spec_key(), synthesize)))
    assert len({k[0] for k in keys}) == 3 and len({k[1] for k in keys}) == 3


# ----------------------------------------------------------------------------- synthesis and report
@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    """The coarse design with W3 over its stiffness-only set, its controller and its scenario figures."""
    from flexctl.report.sections.scenarios import hinf_scenario_robustness

    p = _design(tmp_path_factory.mktemp("w3set"), UNC_STIFF, w3_plants='"uncertainty"')
    spec = load_design(p)
    ctrl = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    return spec, ctrl, hinf_scenario_robustness(spec, ctrl, CACHE.modal)


def test_the_certificate_covers_the_scenario_plants(designed):
    spec, ctrl, hinf = designed
    info = ctrl.info
    assert info["w3_plants"] == "uncertainty" and info["w3_plant_count"] == 3
    plants = tuple(CACHE.modal(scenario_arm(spec.arm, sc)) for sc in scenario_set(spec.uncertainty))
    fit = ctrl.hinf_design.w3_fit
    D = ctrl.design_model
    rows = [list(D.output_labels).index(o) for o in OUTS]
    G = control.ss(D.A, D.B, np.asarray(D.C)[rows], np.asarray(D.D)[rows])       # SI, the measured outputs
    sc = ctrl.hinf_design.output_scale
    errs = _errors_state_space((CACHE.modal(spec.arm), *plants), G, fit.w / (2 * np.pi), "additive", sc)
    np.testing.assert_allclose(fit.error, errs.max(axis=0), rtol=1e-7)
    # the synthesis' certificate is the index of its design on the fitted envelope, recomputed here
    K = ctrl.factory.linear_equivalent
    Ks = control.ss(K.A, np.asarray(K.B) * sc[None, :], K.C, np.asarray(K.D) * sc[None, :])
    again = robust_stability_index(ctrl.hinf_design, Ks, modal=CACHE.modal(spec.arm), outputs=OUTS, plants=plants)
    assert again["w3T_hinf"] == pytest.approx(info["w3T_hinf"], rel=1e-6)
    assert again["error_T_outside"] == pytest.approx(info["error_T_outside"], rel=1e-6)
    # the nominal arm once more among the plants changes neither number
    alone = robust_stability_index(ctrl.hinf_design, Ks, modal=CACHE.modal(spec.arm), outputs=OUTS)
    twice = robust_stability_index(ctrl.hinf_design, Ks, modal=CACHE.modal(spec.arm), outputs=OUTS,
                                   plants=(CACHE.modal(spec.arm.with_()),))
    assert (alone["w3T_hinf"], alone["error_T_outside"]) == (twice["w3T_hinf"], twice["error_T_outside"])
    # the measured small-gain number: sigma(E) sigma(K S) recomputed at its peak frequency
    g = hinf["small_gain"][0]
    assert g["kind"] == "additive" and g["map"] == "K S" and g["n_plants"] == 3 and len(hinf["small_gain"]) == 1
    f = np.array([g["peak_hz"]])
    e = _errors_state_space((CACHE.modal(spec.arm), *plants), G, f, "additive", sc)[:, 0]
    KS = control.feedback(Ks, ctrl.hinf_design.design_model)
    gain = np.linalg.norm(control.frequency_response(KS, 2 * np.pi * f).complex[:, :, 0], 2)
    assert g["error"] == pytest.approx(e.max(), rel=1e-7) and g["gain"] == pytest.approx(gain, rel=1e-7)
    assert g["value"] == pytest.approx(e.max() * gain, rel=1e-7) and hinf["scenarios"][g["plant"]] == int(np.argmax(e)) - 1


def test_the_scenario_section_states_the_certificate_and_the_measured_number(designed):
    from flexctl.report.sections.scenarios import section_scenarios
    from flexctl.verification.scenarios import ScenarioRun, ScenarioStudy

    spec, ctrl, hinf = designed
    rec = {"passed": True, "checks": [{"name": "residual_vibration_mm", "value": 0.1, "limit": 0.5, "unit": "mm",
                                       "passed": True}], "metrics": {}}
    runs = tuple(ScenarioRun(sc, {"linear": rec}, 0.99, []) for sc in scenario_set(spec.uncertainty))
    study = ScenarioStudy(spec.uncertainty, runs, (), (), (), ("cmd 0", "cmd 1"))
    sec = section_scenarios(study, spec, None, hinf)
    text = " ".join(b.text for b in sec.blocks if hasattr(b, "text"))
    c = hinf["certificate"]
    assert (f"||W3 K S||_inf = {c['value']:.4g} at {c['peak_hz']:.4g} Hz over the band W3 was fitted on "
            f"(1 to 2000 Hz)") in text
    assert ("envelope, the largest value at each frequency, of the measured additive error E = G_full - G_red of 3 "
            "full linear plants against the nominal design model: the nominal arm and the 2 scenarios") in text
    g = hinf["small_gain"][0]
    assert f"x sigma(K S) = {g['value']:.4g} at {g['peak_hz']:.4g} Hz" in text
    assert ("; below 1. " if g["value"] < 1 else "; not below 1. ") in text
    assert "above 1 it proves nothing" in text
    assert sec.metrics["hinf"]["certificate"]["w3_plants"] == "uncertainty"
    assert sec.metrics["hinf"]["small_gain"][0]["value"] == g["value"]
    no = section_scenarios(study, spec, None)
    assert "hinf" not in no.metrics and "certificate" not in " ".join(b.text for b in no.blocks if hasattr(b, "text"))


def test_a_nominal_w3_with_a_payload_set_reports_the_output_form_too(tmp_path):
    """The additive design whose W3 is the nominal arm's (w3_plants = "nominal"), with a payload in its
    set: the section gives the output multiplicative number as well, and says why."""
    from flexctl.report.sections.scenarios import _hinf_blocks, hinf_scenario_robustness

    spec = load_design(_design(tmp_path, UNC_PAYLOAD))
    ctrl = synthesize(spec, reduce_for(spec, CACHE), CACHE)
    assert ctrl.info["w3_plants"] == "nominal" and ctrl.info["w3_plant_count"] == 1
    hinf = hinf_scenario_robustness(spec, ctrl, CACHE.modal)
    assert [g["kind"] for g in hinf["small_gain"]] == ["additive", "output"]
    assert hinf["inertia_parameters"] == ["payload_mass"] and hinf["scenarios"] == [-1, 0, 1]
    text = " ".join(b.text for b in _hinf_blocks(hinf, spec))
    assert "of the nominal arm's full linear plant alone (w3_plants = \"nominal\")" in text
    assert f"times w3_scale = {spec.controller_settings['w3_scale']:.4g}" in text
    assert "the additive error of those plants has a double pole at s = 0" in text
    assert f"x sigma(T) = {hinf['small_gain'][1]['value']:.4g}" in text


def test_the_synthesis_section_says_which_plants_w3_bounds():
    """The certificate's reading names the plants W3 was fitted to: the truncated modes of the one full
    plant, or the nominal arm and the scenarios with w3_plants = "uncertainty"."""
    from flexctl.report.sections.synthesis import _certificate_blocks

    one = _certificate_blocks({"w3T_hinf": 0.5, "w3T_peak_hz": 3.0, "certificate": "||W3 T||"})[-1].text
    many = _certificate_blocks({"w3T_hinf": 0.5, "w3T_peak_hz": 3.0, "w3_plant_count": 25})[-1].text
    assert one.endswith("which covers the measured error of the truncated modes.")
    assert "the measured errors of the 25 full plants it was fitted to" in many
    assert "no guarantee" in _certificate_blocks({"w3T_hinf": 2.0, "w3_plant_count": 25})[-1].text
