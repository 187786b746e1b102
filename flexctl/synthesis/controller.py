"""The one controller interface shared by LQG, H-infinity and MPC.

Sign and signal conventions
---------------------------
* ``y`` : measured outputs (deviations from the operating point in the units of
  :data:`flexctl.plant.fe.OUTPUT_NAMES`), shape (ny,), ordered as ``measurements``.
* ``r`` : reference values of those outputs, shape (ny,).
* ``u`` : torque *correction* (N m), shape (2,), added by the harness to the
  rigid-body feed-forward torque; saturation is applied by the harness to the total.

An LTI controller is a ``StateSpace`` from the error ``e = r - y`` to ``u``
(continuous, ``dt = 0``, or discrete at the controller's sample time).  The
harness always runs controllers sampled-data at ``Controller.dt`` through
:meth:`Controller.runtime`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Mapping, Protocol, runtime_checkable

import control
import numpy as np

if TYPE_CHECKING:
    from .hinf import HinfDesign

__all__ = ["Controller", "ControllerRuntime", "LTIRuntime", "discretize_controller"]


@runtime_checkable
class ControllerRuntime(Protocol):
    """A running controller, as the sampled-data loop (:func:`flexctl.verification.loop.run_loop`)
    drives it: :meth:`reset` once, then every sample :meth:`set_feedforward` and :meth:`step`;
    :meth:`statistics` after the run."""

    def reset(self) -> None:
        """Back to the initial state (zero estimate, no history)."""

    def set_feedforward(self, tau_ff_future: np.ndarray) -> None:
        """The feed-forward torque (N m) from this sample on, shape (k, 2), row 0 = this sample;
        called before each :meth:`step`.  A control law that does not use it ignores it."""

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample: measured outputs ``y`` and their references ``r`` -> torque correction (N m)."""

    def statistics(self) -> dict[str, Any] | None:
        """JSON-ready statistics of the run since :meth:`reset` (solver work), or None when the
        controller keeps none."""


def discretize_controller(K: control.StateSpace, dt: float, method: str = "tustin") -> control.StateSpace:
    """Discretize a continuous controller at ``dt`` (s); a discrete one is returned as is
    (its sample time must equal ``dt``)."""
    if K.dt not in (0, None):
        if not np.isclose(K.dt, dt):
            raise ValueError(f"controller sample time {K.dt} differs from dt={dt}")
        return K
    return control.sample_system(K, dt, method=method)


class LTIRuntime:
    """Runs a discrete ``StateSpace`` controller ``e -> u`` one sample at a time."""

    def __init__(self, Kd: control.StateSpace):
        self.A, self.B, self.C, self.D = (np.asarray(m, float) for m in (Kd.A, Kd.B, Kd.C, Kd.D))
        self.x = np.zeros(self.A.shape[0])

    def reset(self) -> None:
        self.x = np.zeros(self.A.shape[0])

    def set_feedforward(self, tau_ff_future: np.ndarray) -> None:
        """Ignored: the LTI controller acts on ``e = r - y`` alone."""

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        # ndarray.dot: the BLAS products of ``@`` with less dispatch (one step per loop sample)
        e = np.asarray(r, float) - np.asarray(y, float)
        x = self.x
        u = self.C.dot(x) + self.D.dot(e)
        self.x = self.A.dot(x) + self.B.dot(e)
        return u

    def statistics(self) -> None:
        """None: a matrix product per sample, no solver work to report."""
        return None


@dataclass(frozen=True, eq=False)
class Controller:
    """A synthesized controller.

    Attributes
    ----------
    kind : str
        ``"lqg"``, ``"hinf"`` or ``"mpc"``.
    dt : float
        Sample time (s) at which the harness runs it (zero-order hold on ``u``).
    measurements : tuple of str
        Names of the measured outputs, the order of ``y`` and ``r``.
    design_model : control.StateSpace
        The reduced plant it was designed on (inputs tau1, tau2; outputs include
        ``measurements``).
    lti : control.StateSpace or None
        For linear controllers: ``e = r - y -> u``, continuous or discrete.
    factory : callable or None
        For stateful controllers (MPC): ``factory() -> ControllerRuntime``.
    settings : mapping
        The validated settings it was built from.
    info : mapping
        JSON-ready summary (gains norms, gamma, closed-loop poles on the design
        model, synthesis time in s, solver data...).
    hinf_design : HinfDesign or None
        H-infinity controllers: the generalized plant, weights, output scaling and measured
        W3 fit the synthesis built (:class:`flexctl.synthesis.hinf.HinfDesign`), which the
        robustness comparison puts around the full plant; None for the other kinds.

    Raises
    ------
    ValueError
        Unless exactly one of ``lti`` and ``factory`` is given, or for ``dt <= 0``.

    Examples
    --------
    :func:`flexctl.lqg`, :func:`flexctl.hinf` and :func:`flexctl.mpc` build controllers; one can
    also be built by hand, here a static gain ``u = diag(2, 1) e`` on the two joint angles:

    >>> import control, numpy as np
    >>> from flexctl import Controller
    >>> gain = control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.diag([2.0, 1.0]))
    >>> K = Controller(kind="lqg", dt=1e-3, measurements=("theta1", "alpha"), design_model=gain, lti=gain)
    >>> K.order, K.runtime().step(y=np.zeros(2), r=np.array([0.1, 0.1]))     # one sample: u in N m
    (0, array([0.2, 0.1]))
    """

    kind: str
    dt: float
    measurements: tuple[str, ...]
    design_model: control.StateSpace
    lti: control.StateSpace | None = None
    factory: Callable[[], ControllerRuntime] | None = None
    settings: Mapping[str, Any] = field(default_factory=dict)
    info: Mapping[str, Any] = field(default_factory=dict)
    hinf_design: HinfDesign | None = None

    def __post_init__(self) -> None:
        if (self.lti is None) == (self.factory is None):
            raise ValueError("a Controller has exactly one of lti or factory")
        if self.dt <= 0:
            raise ValueError(f"dt={self.dt}: the sample time must be > 0")

    @property
    def feedforward_compliance(self) -> np.ndarray | None:
        """``C_ff`` when the controller runs behind the quasi-static feed-forward prefilter, on
        ``e = r + C_ff tau_ff - y`` (its runtime's factory holds it,
        :class:`flexctl.synthesis.hinf.HinfFactory`); None when it runs on ``r - y``."""
        return getattr(self.factory, "C_ff", None)

    @property
    def order(self) -> int:
        """Number of controller states (MPC: its estimator's)."""
        if self.lti is not None:
            return int(self.lti.nstates)
        return int(self.info.get("order", 0))

    def discrete(self) -> control.StateSpace:
        """The LTI controller discretized at ``dt`` (Tustin unless already discrete).

        Returns
        -------
        control.StateSpace
            Discrete ``e -> u`` at sample time ``dt``.

        Raises
        ------
        TypeError
            For a stateful controller (``factory``, MPC), which has no LTI form.

        Examples
        --------
        A continuous first-order lag ``u = 10 / (s + 10) e`` on one measurement:

        >>> import control
        >>> from flexctl import Controller
        >>> lag = control.ss(-10.0, 1.0, 10.0, 0.0)
        >>> Kd = Controller(kind="lqg", dt=1e-2, measurements=("theta1",), design_model=lag, lti=lag).discrete()
        >>> Kd.dt, round(float(Kd.A[0, 0]), 6)                    # Tustin pole (1 - 0.05) / (1 + 0.05)
        (0.01, 0.904762)
        """
        if self.lti is None:
            raise TypeError(f"{self.kind} controller is stateful; it has no LTI form")
        return discretize_controller(self.lti, self.dt)

    def runtime(self) -> ControllerRuntime:
        """A fresh runtime, reset: what the loop calls once per sample.

        Returns
        -------
        ControllerRuntime
            ``step(y, r) -> u`` (N m), from :meth:`discrete` for an LTI controller, from
            ``factory()`` for a stateful one.

        Examples
        --------
        >>> import control, numpy as np
        >>> from flexctl import Controller
        >>> gain = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), [[3.0], [0.0]])
        >>> rt = Controller(kind="lqg", dt=1e-3, measurements=("tip",), design_model=gain, lti=gain).runtime()
        >>> rt.step(y=np.array([0.01]), r=np.array([0.0]))        # e = r - y = -0.01 m
        array([-0.03,  0.  ])
        """
        rt = LTIRuntime(self.discrete()) if self.lti is not None else self.factory()
        rt.reset()
        return rt
