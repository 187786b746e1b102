"""The design's maneuver in closed loop on the full linear plant, with the Python controller or with
its generated C (:class:`~flexctl.export.cbuild.CController`): the same plant, reference,
feed-forward, seeded noise and saturation as :func:`flexctl.verification.verify` (``linear``)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..pipeline import ModelCache
from ..synthesis.controller import Controller

if TYPE_CHECKING:
    from ..spec import DesignSpec

__all__ = ["LoopSetup", "loop_setup", "python_loop", "c_loop", "feedforward_rows"]


@dataclass(frozen=True, eq=False)
class LoopSetup:
    """Plant, reference and noise of one design's full-linear-plant run."""

    plant: Any
    ref: Any
    r_all: np.ndarray
    noise: np.ndarray
    measured: list[int]
    torque_limit: tuple[float, float]
    divergence: tuple[float, float]


def loop_setup(spec: DesignSpec, controller: Controller, cache: ModelCache | None = None) -> LoopSetup:
    """The full linear plant and the maneuver of ``spec``, as the verification harness builds them
    (``cache``: where the arm's modal model is kept)."""
    from ..pipeline import modal_for
    from ..spec import design_outputs
    from ..plant.modal import full_plant
    from ..verification.linear import LinearPlant
    from ..verification.loop import measurement_noise
    from ..verification.reference import build_reference

    ref = build_reference(spec)
    outputs = tuple(dict.fromkeys(design_outputs(spec) + tuple(controller.measurements)))
    plant = LinearPlant(full_plant(modal_for(spec.arm, cache), outputs), ref.dt, outputs)
    noise = measurement_noise(spec.measurements.noise_std, ref.n, spec.measurements.seed)
    v = spec.verification
    return LoopSetup(plant=plant, ref=ref, r_all=ref.outputs(outputs, "linear"), noise=noise,
                     measured=[outputs.index(o) for o in controller.measurements],
                     torque_limit=spec.torque_limit, divergence=(v.divergence_tip, v.divergence_joint))


def python_loop(setup: LoopSetup, controller: Controller):
    """``run_loop`` sample by sample (the Python controller's own ``step``) -> LoopRecord.

    Run with single-threaded BLAS, so that the reference's rounding does not depend on the thread
    count: where an MPC's torque bounds are active, rounding differences of 1e-16 can change the
    solver's active-set path and so its answer within the solver's termination tolerance, far more
    than the 1e-7 N m the C is held to.
    """
    from .._blas import single_threaded_blas
    from ..verification.loop import run_loop

    with single_threaded_blas():
        return run_loop(setup.plant, controller, setup.ref, setup.r_all, torque_limit=setup.torque_limit,
                        noise=setup.noise, divergence_tip=setup.divergence[0],
                        divergence_joint=setup.divergence[1], method="stepwise")


def feedforward_rows(tau_ff: np.ndarray, k: int, rows: int) -> np.ndarray:
    """``tau_ff[k:k + rows]``, padded with the last row (the preview the C step reads)."""
    f = tau_ff[k:k + rows]
    if f.shape[0] < rows:
        f = np.vstack([f, np.repeat(tau_ff[-1:], rows - f.shape[0], axis=0)])
    return f


def c_loop(setup: LoopSetup, cctrl: Any, n: int | None = None) -> dict[str, np.ndarray]:
    """The same loop with the compiled controller: ``{y, tau, flags}`` per sample (``n`` samples,
    default the whole maneuver)."""
    plant, ref = setup.plant, setup.ref
    n = ref.n if n is None else int(n)
    mi = setup.measured
    r_meas = setup.r_all[:, mi]
    Y = np.zeros((n, len(mi)))
    TAU = np.zeros((n, 2))
    FLAGS = np.zeros(n, int)
    plant.reset()
    cctrl.reset()
    for k in range(n):
        y = plant.read()[mi] + setup.noise[k]
        Y[k] = y
        TAU[k], FLAGS[k] = cctrl.step(y, r_meas[k], feedforward_rows(ref.tau_ff, k, cctrl.ff_rows))
        if k < n - 1:
            plant.step(TAU[k])
    return {"y": Y, "tau": TAU, "flags": FLAGS}
