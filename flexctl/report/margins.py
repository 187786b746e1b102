"""Loop-at-a-time stability margins of an LTI controller on a plant (the report's entry point).

The computation lives in :mod:`flexctl.verification.robustness` (sampled-data: the plant
ZOH-discretized at the controller's ``dt``, the controller as run); this module keeps the
report's original call ``input_loop_margins(controller, plant)``.

Conventions: ``u = K e``, ``e = r - y``: with ``r = 0`` the plant input sees
``u = -K G u``, so the loop gain is ``L = K G`` (negative feedback).
"""
from __future__ import annotations

import control

from ..verification.robustness import LoopMargins, feedback_controller, loop_margins

__all__ = ["LoopMargins", "input_loop_margins"]


def input_loop_margins(controller, plant: control.StateSpace) -> tuple[LoopMargins, ...]:
    """Margins of each plant-input loop of ``controller`` on ``plant``.

    Parameters
    ----------
    controller : Controller
        With an LTI form (``controller.lti`` or ``factory.linear_equivalent``), ``e -> u``.
    plant : control.StateSpace
        Inputs ``tau1, tau2`` (N m); outputs include ``controller.measurements``.

    Returns
    -------
    tuple of LoopMargins
        One per plant input.
    """
    try:
        K = feedback_controller(controller)
    except TypeError:
        raise TypeError(f"{controller.kind} controller has no LTI form: no loop margins") from None
    return loop_margins(K, plant, controller.measurements, controller.dt).loops
