"""The ``[mpc]`` estimator defaults: a design file that leaves out ``offset_free``, ``disturbance``
and ``disturbance_noise`` gets a full linear loop that is stable on the seed arm.

The file is ``designs/mpc.toml`` without those three keys; its loop is compared with the shipped
file's (which sets ``offset_free = false``) and with the same file asking for ``offset_free = true``
at the other defaults, which is unstable (spectral radius 1.0147, the truncated 66.7-136 Hz modes).
Spectral radii are those of :func:`flexctl.verification.closed_loop_modes` on the 404-state plant.
"""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from flexctl.design import load_design
from flexctl.pipeline import modal_for, synthesize
from flexctl.plant.modal import full_plant
from flexctl.settings import MPCSettings
from flexctl.verification import closed_loop_modes
from flexctl.verification.harness import linear_form

DESIGNS = Path(__file__).resolve().parents[1] / "designs"
ESTIMATOR_KEYS = ("offset_free", "disturbance", "disturbance_noise")


def _without_estimator_keys(tmp_path: Path, extra: str = "") -> Path:
    text = (DESIGNS / "mpc.toml").read_text(encoding="utf-8")
    text = text.replace('plant = "seed_arm.toml"', f"plant = {str(DESIGNS / 'seed_arm.toml')!r}")
    lines = [ln for ln in text.splitlines() if not re.match(rf"({'|'.join(ESTIMATOR_KEYS)})\s*=", ln)]
    text = "\n".join(lines).replace("\n[mpc]\n", "\n[mpc]\n" + extra, 1) + "\n"
    path = tmp_path / ("mpc_defaults.toml" if not extra else "mpc_offset_free.toml")
    path.write_text(text, encoding="utf-8")
    table = tomllib.loads(text)["mpc"]
    shipped = tomllib.loads((DESIGNS / "mpc.toml").read_text(encoding="utf-8"))["mpc"]
    assert {k: v for k, v in shipped.items() if k not in ESTIMATOR_KEYS} == {
        k: v for k, v in table.items() if k not in ESTIMATOR_KEYS}
    return path


def _full_linear_modes(path: Path):
    spec = load_design(path)
    controller = synthesize(spec)
    modes = closed_loop_modes(linear_form(controller), full_plant(modal_for(spec.arm), controller.measurements))
    return controller, modes


def test_default_estimator_is_not_offset_free():
    assert MPCSettings().offset_free is False


def test_file_without_estimator_keys_has_a_stable_full_linear_loop(tmp_path):
    path = _without_estimator_keys(tmp_path)
    assert not set(ESTIMATOR_KEYS) & set(tomllib.loads(path.read_text())["mpc"])
    controller, modes = _full_linear_modes(path)
    assert controller.info["offset_free"] is False and controller.info["disturbance"] == "none"
    assert modes.n_plant_states == 404
    assert modes.spectral_radius < 1.0 and modes.stable and modes.unstable() == []
    # the same loop as the shipped design's, which sets offset_free = false
    _, shipped = _full_linear_modes(DESIGNS / "mpc.toml")
    assert modes.spectral_radius == pytest.approx(shipped.spectral_radius, rel=1e-12)


def test_offset_free_at_the_other_defaults_is_unstable_on_the_full_plant(tmp_path):
    """What the default avoids: the ``input`` disturbances at the default ``disturbance_noise``."""
    controller, modes = _full_linear_modes(_without_estimator_keys(tmp_path, "offset_free = true\n"))
    assert controller.info["offset_free"] is True and controller.info["disturbance"] == "input"
    assert modes.spectral_radius > 1.01
    assert {u["plant_mode"] for u in modes.unstable()} >= {6, 7}      # the truncated 66.7 and 81.7 Hz modes


def test_offset_free_runtime_equals_its_linear_equivalent(tmp_path):
    """The offset-free runtime (now asked for explicitly) is the LTI controller the eigen-analysis
    reads while no bound is active, as the default runtime is (tests/test_mpc.py)."""
    import numpy as np

    spec = load_design(_without_estimator_keys(tmp_path, "offset_free = true\n"))
    controller = synthesize(spec)
    K = controller.factory.linear_equivalent
    assert controller.info["offset_free"] is True and K.nstates == controller.order
    A, B, C, D = (np.asarray(m) for m in (K.A, K.B, K.C, K.D))
    rt = controller.runtime()
    rng = np.random.default_rng(0)
    xk = np.zeros(K.nstates)
    for _ in range(60):
        y = 1e-6 * rng.standard_normal(3)          # small: no bound is reached
        u_lin = C @ xk - D @ y
        xk = A @ xk - B @ y
        np.testing.assert_allclose(rt.step(y, np.zeros(3)), u_lin, atol=1e-9 * max(1.0, np.max(np.abs(u_lin))))
    assert rt.statistics()["bound_active_steps"] == 0
