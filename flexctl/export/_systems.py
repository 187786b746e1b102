"""What an export bundle holds, as plain arrays: the controller, the plants, the maneuver.

Every linear system is a mapping with the fields MATLAB's ``ss(A, B, C, D, Ts)`` needs
(``Ts = 0`` for continuous time) and its signal names and units::

    {"A", "B", "C", "D": 2-D float arrays, "Ts": float (s),
     "InputName", "InputUnit", "OutputName", "OutputUnit", "StateName": lists of str}

The controller's inputs are the errors ``e = r - y`` of the measured outputs (the
controller convention of :mod:`flexctl.synthesis.controller`), its outputs the torque
corrections ``u`` (N m) added to the feed-forward before the saturation of the total.
"""
from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import control
import numpy as np

from ..pipeline import ModelCache
from ..plant.fe import OUTPUT_NAMES
from ..synthesis.controller import Controller, discretize_controller
from .formats import CODEGEN_SOLVER

if TYPE_CHECKING:
    from ..spec import DesignSpec

__all__ = ["system_record", "controller_records", "plant_records", "maneuver_record", "provenance",
           "unit_of", "controller_form", "codegen_controller"]


def unit_of(signal: str) -> str:
    """SI unit of a plant output or input name (``tau1`` -> ``N m``, ``tip`` -> ``m``)."""
    if signal.startswith("tau"):
        return "N m"
    return OUTPUT_NAMES[signal].split(",")[0] if signal in OUTPUT_NAMES else ""


def system_record(sys: control.StateSpace, *, inputs=None, outputs=None, Ts: float | None = None) -> dict[str, Any]:
    """The mapping of one linear system (module docstring); ``Ts`` defaults to ``sys.dt`` (0 continuous)."""
    ins = list(inputs if inputs is not None else sys.input_labels)
    outs = list(outputs if outputs is not None else sys.output_labels)
    dt = float(sys.dt or 0.0) if Ts is None else float(Ts)
    return {"A": np.asarray(sys.A, float), "B": np.asarray(sys.B, float), "C": np.asarray(sys.C, float),
            "D": np.asarray(sys.D, float), "Ts": dt,
            "InputName": ins, "InputUnit": [unit_of(s.removeprefix("e_").removeprefix("u_")) for s in ins],
            "OutputName": outs, "OutputUnit": [unit_of(s.removeprefix("e_").removeprefix("u_")) for s in outs],
            "StateName": [str(s) for s in sys.state_labels]}


def controller_form(controller: Controller) -> tuple[control.StateSpace, str, np.ndarray | None]:
    """``(Kd, form, C_ff)``: the discrete ``e -> u`` controller run at ``dt``, what it is, and the
    H-infinity feed-forward prefilter's compliance (``e = r + C_ff tau_ff - y``) or None.

    For an MPC ``Kd`` is its unconstrained linear equivalent (exact while no bound is active).
    """
    if controller.lti is not None:
        return controller.discrete(), "lti", None
    f = controller.factory
    lin = getattr(f, "linear_equivalent", None)
    if lin is None:
        raise TypeError(f"{controller.kind} controller has no linear form to export")
    C_ff = controller.feedforward_compliance
    form = "lti+prefilter" if C_ff is not None else "mpc_linear_equivalent"
    return discretize_controller(lin, controller.dt), form, None if C_ff is None else np.asarray(C_ff, float)


def controller_records(spec: DesignSpec, controller: Controller) -> dict[str, Any]:
    """``controller`` (the discrete system), and ``prefilter`` / ``mpc`` data when the controller has them."""
    Kd, form, C_ff = controller_form(controller)
    meas = list(controller.measurements)
    rec = system_record(Kd, inputs=[f"e_{m}" for m in meas], outputs=["u_tau1", "u_tau2"], Ts=controller.dt)
    rec.update(kind=controller.kind, form=form, TorqueLimit=np.asarray(spec.torque_limit, float),
               Measurements=meas)
    out: dict[str, Any] = {"controller": rec}
    if C_ff is not None:
        out["prefilter"] = {"C_ff": C_ff, "OutputName": meas, "InputName": ["tau_ff1", "tau_ff2"],
                            "note": "e = r + C_ff * tau_ff - y: quasi-static compliance added to the reference"}
    if controller.kind == "mpc":
        out["mpc"] = mpc_record(controller)
    return out


def mpc_record(controller: Controller) -> dict[str, Any]:
    """Prediction model, weights, Kalman gain, terminal cost and QP data of an MPC (see docs/export.md)."""
    f = controller.factory
    p = f.problem
    qp = f().qp                          # a runtime's ParametricQP: the QP data the controller solves
    qd = qp.data()
    nd = int(f.nd)
    Bf = np.zeros_like(p.B) if f.Bf is None else np.asarray(f.Bf, float)
    return {"Ad": p.A, "Bd": p.B, "Bf": Bf, "Cm": np.asarray(f.Cm, float), "Dm": np.asarray(f.Dm, float),
            "Cy": p.Cy, "Qy": p.Qy, "R": p.R, "S": p.S, "N": p.N, "Cs": p.Cs, "s_max": p.s_max,
            "rho1": float(p.rho1), "rho2": float(p.rho2), "M": np.asarray(f.M, float), "nd": nd,
            "disturbance": f.disturbance.kind, "Bdist": f.disturbance.Bd, "Cdist": f.disturbance.Cd,
            "Tx": f.disturbance.Tx, "Tu": f.disturbance.Tu,
            "K_lqr": qp.K, "P": qp.P, "solver": f.solver, "formulation": f.formulation,
            "warm_start": bool(f.warm_start), "TorqueLimit": np.asarray(f.limit, float),
            "qp_H": _dense(qd.H), "qp_A": _dense(qd.A), "qp_g0": qd.g0, "qp_Gz": qd.Gz,
            "qp_Az_lb": qd.Az_lb, "qp_lba0": qd.lba0, "qp_uba0": qd.uba0,
            **({} if f.gain is None else {"ffgain_std": float(controller.settings["feedforward_gain_std"]),
                                          "ffgain_Br": f.gain.Br, "ffgain_P0": f.gain.P0, "ffgain_W": f.gain.W,
                                          "ffgain_V": f.gain.V})}


def _dense(M) -> np.ndarray:
    return np.asarray(M.full() if hasattr(M, "full") else M, float)


def plant_records(spec: DesignSpec, controller: Controller, cache: ModelCache | None = None) -> dict[str, Any]:
    """The controller's design model (the reduced model it was synthesized on) and the full linear
    plant, continuous and ZOH-discrete at ``dt`` (``cache``: where the arm's modal model is kept)."""
    from ..pipeline import modal_for
    from ..spec import design_outputs
    from ..plant.modal import full_plant
    from ..lti.zoh import zoh_discretize

    dt = controller.dt
    design = controller.design_model
    outputs = list(dict.fromkeys(design_outputs(spec) + tuple(controller.measurements)))
    full = full_plant(modal_for(spec.arm, cache), outputs)
    out: dict[str, Any] = {}
    for name, sys in (("design_model", design), ("plant", full)):
        out[f"{name}_c"] = system_record(sys, Ts=0.0)
        z = zoh_discretize(sys, dt)
        out[f"{name}_d"] = system_record(control.ss(z.dense(), z.Bd, z.C, z.D, dt, inputs=list(sys.input_labels),
                                                    outputs=list(sys.output_labels),
                                                    states=list(sys.state_labels)))
    return out


def maneuver_record(spec: DesignSpec, controller: Controller) -> dict[str, Any]:
    """The design's maneuver at the controller rate: time, rigid reference, feed-forward torque, and
    the reference of the measured outputs in the linear plant's coordinates."""
    from ..verification.reference import build_reference

    ref = build_reference(spec)
    meas = list(controller.measurements)
    return {"t": ref.t, "q": ref.q, "qd": ref.qd, "q_names": ["theta1", "alpha"], "tau_ff": ref.tau_ff,
            "r": ref.outputs(tuple(meas), "linear"), "r_names": meas, "dt": ref.dt,
            "noise_std": np.asarray(spec.measurements.noise_std, float), "noise_seed": spec.measurements.seed,
            "t_motion_end": ref.t_motion_end}


def _sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def provenance(spec: DesignSpec) -> dict[str, Any]:
    """Design and arm file (path, SHA-256) and the versions of flexctl and its numerical dependencies."""
    from .._versions import versions

    v = versions()
    return {"design_file": str(spec.file), "design_sha256": _sha256(spec.file),
            "arm_file": str(spec.plant_file), "arm_sha256": _sha256(spec.plant_file),
            "design_name": spec.name, "flexctl_version": v["flexctl"],
            "versions": {k: v[k] for k in ("python", "numpy", "scipy", "control", "casadi")}}


def codegen_controller(controller: Controller) -> Controller:
    """An MPC rebuilt with the :data:`CODEGEN_SOLVER` QP solve (the one whose C is generated),
    everything else identical (the controller itself when it already uses it); any other controller
    is returned as is."""
    if controller.kind != "mpc":
        return controller
    f = controller.factory
    if f.solver == CODEGEN_SOLVER:
        return controller
    from ..synthesis.mpc import MPCFactory

    g = MPCFactory(f.problem, f.formulation, CODEGEN_SOLVER, f.Cm, f.M, f.disturbance, f.limit, f.dt, f.warm_start,
                   f.Dm, f.Bf, f.gain)
    return Controller(kind="mpc", dt=controller.dt, measurements=controller.measurements,
                      design_model=controller.design_model, factory=g,
                      settings={**controller.settings, "solver": CODEGEN_SOLVER},
                      info={**controller.info, "solver": CODEGEN_SOLVER})
