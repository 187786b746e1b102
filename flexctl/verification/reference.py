"""The one reference maneuver every plant is verified on, sampled at the controller rate.

Coordinates (important; see ``designs/README.md``)
---------------------------------------------------
The rigid reference is ``(theta1, alpha)`` (rad), alpha the relative joint-2 angle.
Its outputs are given in the coordinates of each plant:

``linear`` (reduced and full linear plants)
    absolute small displacements about the straight arm at rest at theta1 = 0:
    ``theta1``, ``theta2 = theta1 + alpha``, ``alpha``, ``tip = (L1 + L2) theta1 + L2 alpha``
    (the rigid part of u_{N,2}, the paper's G31 output), zero ``tip_deflection`` and strains.
    The linear plant is the linearization at rest; for a large move its "tip" is the
    small-angle rigid tip coordinate, not a position.
``nonlinear`` (floating-frame 202-DOF plant)
    ``theta1``, ``theta2 = theta1 + alpha`` (absolute), ``alpha``, ``tip`` = offset of the
    rigid tip across the reference line (the straight arm at theta1_ref(t)): ``L2 sin alpha``;
    the plant's ``tip`` is read across the same line, so its deviation linearizes to the
    linear plant's; zero ``tip_deflection`` and strains.

The controller always receives ``y`` and ``r`` in the same coordinates, so it acts
on ``e = r - y``, the deviation from the rigid motion, on every plant.

Feed-forward
------------
``tau_ff[k]`` is the rigid inverse dynamics at mid-sample ``t_k + dt/2`` and is held
(ZOH) over ``[t_k, t_k + dt)`` like the feedback: a second-order accurate hold of the
continuous feed-forward.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics.feedforward import feedforward
from ..dynamics.rigid import RigidArm
from ..dynamics.trajectory import minimum_jerk, quintic, waypoints

__all__ = ["Reference", "build_reference", "reference_for", "maneuver_trajectory", "trajectory_for"]


def trajectory_for(spec):
    """The joint-space trajectory (relative coordinates) of ``spec.maneuver``."""
    return maneuver_trajectory(spec.maneuver)


def maneuver_trajectory(mv):
    """The joint-space trajectory (relative coordinates) of the maneuver ``mv`` (a ``ManeuverSpec``)."""
    start = (mv.theta1[0], mv.alpha[0])
    end = (mv.theta1[-1], mv.alpha[-1])
    if mv.kind == "quintic":
        return quintic(start, end, mv.duration, coordinates="relative")
    if mv.kind == "minimum_jerk":
        return minimum_jerk(start, end, mv.duration, coordinates="relative")
    points = np.column_stack([mv.theta1, mv.alpha])
    return waypoints(points, np.diff(mv.times), coordinates="relative")


@dataclass(frozen=True, eq=False)
class Reference:
    """Rigid reference sampled at ``t_k = k dt``, ``k = 0..n-1``.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample instants (s).
    dt : float
        Controller sample time (s).
    q, qd : ndarray, shape (n, 2)
        (theta1, alpha) in rad and rad/s.
    tau_ff : ndarray, shape (n, 2)
        Feed-forward torques (N m) held over each sample.
    tip_xy : ndarray, shape (n, 2)
        Rigid tip position (m).
    t_motion_end : float
        End of the motion (s).
    tip_travel : float
        Length of the rigid tip path (m), the 2 % settling band's base.
    lengths : tuple of float
        (L1, L2) in m.
    t_final : float, optional
        Simulated time (s): the motion plus the hold (default the last sample instant).

    Examples
    --------
    >>> import flexctl
    >>> arm = flexctl.load_arm("designs/seed_arm.toml")
    >>> move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
    >>> ref = flexctl.reference(arm, move, 1e-3)
    >>> ref.n, ref.t_final, ref.q[-1].round(12).tolist()     # samples, s, rad
    (1001, 1.0, [0.5, 0.0])
    """

    t: np.ndarray
    dt: float
    q: np.ndarray
    qd: np.ndarray
    tau_ff: np.ndarray
    tip_xy: np.ndarray
    t_motion_end: float
    tip_travel: float
    lengths: tuple[float, float]
    t_final: float | None = None

    def __post_init__(self) -> None:
        if self.t_final is None:
            object.__setattr__(self, "t_final", float(self.t[-1]))

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.t.shape[0]

    def outputs(self, names: tuple[str, ...], coordinates: str) -> np.ndarray:
        """Reference values of ``names`` at every sample, shape (n, len(names)).

        Parameters
        ----------
        names : tuple of str
            Output names (theta1, theta2, alpha, tip, tip_deflection, strain1, strain2).
        coordinates : {'linear', 'nonlinear'}
            The plant's coordinates (module docstring).

        Returns
        -------
        ndarray, shape (n, len(names))
            One column per name, in its unit (rad, m, strain).

        Raises
        ------
        ValueError
            For unknown ``coordinates`` or an unknown output name.

        Examples
        --------
        On the linear plants the rigid tip of a joint-1 move is ``(L1 + L2) theta1``:

        >>> import flexctl
        >>> arm = flexctl.load_arm("designs/seed_arm.toml")
        >>> move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
        >>> ref = flexctl.reference(arm, move, 1e-3)
        >>> theta1, tip = ref.outputs(("theta1", "tip"), "linear")[-1]
        >>> bool(abs(tip - sum(ref.lengths) * theta1) < 1e-15), round(float(theta1), 12)
        (True, 0.5)
        """
        if coordinates not in ("linear", "nonlinear"):
            raise ValueError(f"coordinates={coordinates!r}: must be one of ('linear', 'nonlinear')")
        L1, L2 = self.lengths
        th1, al = self.q[:, 0], self.q[:, 1]
        if coordinates == "linear":        # deviations from the start pose (the linearization point)
            th1, al = th1 - th1[0], al - al[0]
        tip = (L1 + L2) * th1 + L2 * al if coordinates == "linear" else L2 * np.sin(al)
        zero = np.zeros_like(th1)
        table = {"theta1": th1, "theta2": th1 + al, "alpha": al, "tip": tip,
                 "tip_deflection": zero, "strain1": zero, "strain2": zero}
        unknown = [o for o in names if o not in table]
        if unknown:
            raise ValueError(f"unknown output {unknown[0]!r}: must be one of {list(table)}")
        return np.column_stack([table[o] for o in names])


def build_reference(spec) -> Reference:
    """The reference maneuver of ``spec`` at its sample time, with the rigid feed-forward."""
    return reference_for(spec.arm, spec.maneuver, spec.sample_time)


def reference_for(arm, mv, dt: float) -> Reference:
    """The maneuver ``mv`` (a ``ManeuverSpec``) of ``arm`` (``ArmParams``) sampled at ``dt`` (s),
    with the rigid feed-forward of ``arm``."""
    n = int(round(mv.t_final / dt)) + 1
    t = np.arange(n) * dt
    traj = maneuver_trajectory(mv)
    rigid = RigidArm.from_params(arm)
    q, qd, _ = traj.evaluate(t)
    tau = feedforward(rigid, traj, t + 0.5 * dt)
    th_abs = np.column_stack([q[:, 0], q[:, 0] + q[:, 1]])
    tip_xy = rigid.tip_position(th_abs)
    fine = np.linspace(0.0, mv.duration, 4001)
    qf, _, _ = traj.evaluate(fine)
    pf = rigid.tip_position(np.column_stack([qf[:, 0], qf[:, 0] + qf[:, 1]]))
    travel = float(np.sum(np.linalg.norm(np.diff(pf, axis=0), axis=1)))
    return Reference(t=t, dt=dt, q=q, qd=qd, tau_ff=tau, tip_xy=tip_xy, t_motion_end=mv.duration,
                     tip_travel=travel, lengths=rigid.lengths, t_final=mv.t_final)
