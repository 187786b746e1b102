"""``flexctl design``'s pole rows: a discrete pole by its continuous equivalent ``s = ln(z)/dt``
(principal branch) with its ``|z|``, a deadbeat pole (``z = 0``) as such, with no numpy warning."""
from __future__ import annotations

import math
import warnings

from pathlib import Path

import numpy as np

from flexctl.cli import main
from flexctl.cli.design import pole_rows

DT = 0.005
MPC = Path(__file__).resolve().parents[1] / "designs" / "mpc.toml"


def _row(s: complex, absz: float | None) -> str:
    mag = abs(s)
    text = f"{s.real:12.4f} {s.imag:+12.4f}j   {mag / (2 * math.pi):9.3f} Hz   zeta {-s.real / mag:.4f}"
    return text + (f"   |z| {absz:.6f}" if absz is not None else "")


def test_discrete_rows_closed_form_and_deadbeat_last():
    pair = 0.9 * np.exp(0.3j)
    poles = np.array([0.0, 0.5, pair, np.conj(pair), 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows = pole_rows(poles, DT)
    s_pair = complex(math.log(0.9), 0.3) / DT          # -21.0721 + 60j, |s| 63.6
    s_real = math.log(0.5) / DT                         # -138.629
    assert rows == [_row(s_pair, 0.9), _row(complex(s_real, 0.0), 0.5),
                    "z = 0 (deadbeat: no continuous equivalent, no frequency)",
                    "z = 0 (deadbeat: no continuous equivalent, no frequency)"]
    assert "-138.6294" in rows[1] and "60.0000j" in rows[0]


def test_continuous_poles_are_shown_as_they_are():
    """``s = 0`` of a continuous set is an integrator (damping 1 by convention), not a deadbeat pole."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows = pole_rows(np.array([-3.0 + 4.0j, -3.0 - 4.0j]), None)
    assert rows == [_row(complex(-3.0, 4.0), None)]
    assert "0.796 Hz" in rows[0] and "zeta 0.6000" in rows[0]      # |s| = 5 rad/s, zeta = 3/5


def test_mpc_design_prints_its_deadbeat_poles_without_warnings(capsys):
    """The shipped MPC design's closed loop on its design model has poles at exactly z = 0."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["design", str(MPC)]) == 0
    out = capsys.readouterr().out
    assert out.count("z = 0 (deadbeat") >= 1
    for bad in ("nan", "inf "):
        assert bad not in out
    rows = [ln for ln in out.splitlines() if ln.startswith("    ")]
    assert all("|z|" in r or "deadbeat" in r for r in rows)
