"""Results of the public API as dataclasses named after the design file's requirement keys.

:class:`Verification` is one closed-loop run on one plant: the measured value of every
requirement of ``[requirements]`` under the requirement's own name and unit
(``residual_vibration_mm`` in mm, ``settling_time`` in s, ...), the pass/fail
:class:`Check` of each requirement given, and the full time series.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any


if TYPE_CHECKING:
    from .verification.harness import VerificationResult

__all__ = ["Check", "Verification"]


@dataclass(frozen=True)
class Check:
    """One requirement checked on one run.

    Parameters
    ----------
    name : str
        The requirement key as the design file's ``[requirements]`` writes it
        (``residual_vibration_mm``, ``settling_time``, ...), or a check that every run gets:
        ``no_divergence``, ``closed_loop_stable``.
    value : float or None
        The measured value in ``unit``; None when it could not be measured (a diverged run).
    limit : float
        The requirement's limit in ``unit``.
    unit : str
        ``mm``, ``s``, ``1`` (a ratio), ``|z|`` (a spectral radius) or empty.
    passed : bool
        ``value`` meets ``limit``.
    note : str
        What the value is, or why it is missing.

    Examples
    --------
    >>> from flexctl.results import Check
    >>> Check("overshoot_mm", 0.2, 1.0, "mm", True).passed
    True
    """

    name: str
    value: float | None
    limit: float
    unit: str
    passed: bool
    note: str = ""


@dataclass(frozen=True, eq=False)
class Verification:
    """One closed-loop verification: the requirement values, their checks and the time series.

    Field names and units are those of the design file's ``[requirements]`` keys.

    Parameters
    ----------
    plant : str
        ``reduced``, ``linear`` or ``nonlinear``.
    passed : bool
        Every check passed.
    diverged : bool
        The run was stopped early (``reason`` says why).
    reason : str
        Why the run stopped early; empty when it ran to the end.
    residual_vibration_mm : float or None
        Peak ``|tip deflection|`` (mm) in the residual window after the motion; None when the
        run did not complete.
    settling_time : float or None
        Time (s) from the start of the motion from which the tip stays within the settling
        band of its target; None when it did not settle.
    max_tip_error_mm : float
        Peak tip tracking error (mm) over the whole run.
    final_tip_error_mm : float or None
        Largest distance (mm) of the tip to its target over the last 0.1 s of the run.
    overshoot_mm : float or None
        Tip travel (mm) past the target along the path.
    min_damping : float or None
        Least damping ratio (1) of the closed loop with this plant's linear model (the full
        linear plant for ``nonlinear``); None for a controller without a linear form.
    max_torque_fraction : float
        Peak commanded ``|tau_ff + u|`` over the torque limit (1), the larger joint.
    closed_loop_stable : bool or None
        Every eigenvalue of that linear closed loop inside the unit circle.
    checks : tuple of Check
        One per requirement given, plus ``no_divergence`` and ``closed_loop_stable``.
    series : VerificationResult
        The time series and the harness's JSON metrics (``series.metrics``, SI units).

    Examples
    --------
    An LQG run on the design model of a coarse (4 elements per link) seed arm:

    >>> import flexctl
    >>> arm = flexctl.load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
    >>> red = flexctl.reduce_model(flexctl.modal_analysis(flexctl.build_fe_model(arm)), measure=False)
    >>> K = flexctl.lqg(red.system, ("theta1", "alpha", "tip_deflection"), flexctl.LQGSettings(q_tip=1e5), 1e-3)
    >>> move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
    >>> res = flexctl.verify(K, red.system, flexctl.reference(arm, move, 1e-3), (1.0, 0.5), name="reduced",
    ...                      requirements=flexctl.Requirements(max_torque_fraction=1.0))
    >>> res.plant, res.diverged, res.settling_time is None or res.settling_time > 0
    ('reduced', False, True)
    >>> 0 < res.max_torque_fraction < 1, res.check("max_torque_fraction").passed
    (True, True)
    """

    plant: str
    passed: bool
    diverged: bool
    reason: str
    residual_vibration_mm: float | None
    settling_time: float | None
    max_tip_error_mm: float
    final_tip_error_mm: float | None
    overshoot_mm: float | None
    min_damping: float | None
    max_torque_fraction: float
    closed_loop_stable: bool | None
    checks: tuple[Check, ...]
    series: "VerificationResult"

    @classmethod
    def from_result(cls, result: "VerificationResult") -> "Verification":
        """The requirement-named values of a harness result.

        Parameters
        ----------
        result : VerificationResult
            From :func:`flexctl.verification.harness.run_verification` (or ``verify``).

        Returns
        -------
        Verification
            Its values in the requirement keys' units (mm, s, 1).

        Examples
        --------
        >>> import flexctl
        >>> arm = flexctl.load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
        >>> red = flexctl.reduce_model(flexctl.modal_analysis(flexctl.build_fe_model(arm)), measure=False)
        >>> K = flexctl.lqg(red.system, ("theta1", "alpha", "tip_deflection"), flexctl.LQGSettings(q_tip=1e5), 1e-3)
        >>> move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
        >>> res = flexctl.verify(K, red.system, flexctl.reference(arm, move, 1e-3), (1.0, 0.5), name="reduced",
        ...                      requirements=flexctl.Requirements(max_torque_fraction=1.0))
        >>> from flexctl.results import Verification
        >>> again = Verification.from_result(res.series)
        >>> again.to_dict() == res.to_dict()
        True
        """
        m = result.metrics

        def mm(key: str) -> float | None:
            v = m.get(key)
            return None if v is None else 1e3 * float(v)

        loop = m.get("closed_loop")
        peak = max(float(c) / float(lim) for c, lim in zip(m["torque_command_peak_Nm"], m["torque_limit_Nm"]))
        return cls(plant=result.plant, passed=bool(result.passed), diverged=bool(result.diverged),
                   reason=result.reason, residual_vibration_mm=mm("residual_vibration_m"),
                   settling_time=m.get("settling_time_s"), max_tip_error_mm=mm("tip_error_max_m"),
                   final_tip_error_mm=mm("tip_position_error_final_m"), overshoot_mm=mm("overshoot_m"),
                   min_damping=None if loop is None else float(loop["min_damping"]),
                   max_torque_fraction=peak, closed_loop_stable=None if loop is None else bool(loop["stable"]),
                   checks=tuple(Check(**c) for c in result.checks), series=result)

    def check(self, name: str) -> Check:
        """The check named ``name``.

        Parameters
        ----------
        name : str
            A requirement key, e.g. ``residual_vibration_mm``.

        Returns
        -------
        Check
            The first check of that name.

        Raises
        ------
        KeyError
            When no such requirement was checked.

        Examples
        --------
        >>> import flexctl
        >>> arm = flexctl.load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
        >>> red = flexctl.reduce_model(flexctl.modal_analysis(flexctl.build_fe_model(arm)), measure=False)
        >>> K = flexctl.lqg(red.system, ("theta1", "alpha", "tip_deflection"), flexctl.LQGSettings(q_tip=1e5), 1e-3)
        >>> move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
        >>> res = flexctl.verify(K, red.system, flexctl.reference(arm, move, 1e-3), (1.0, 0.5), name="reduced",
        ...                      requirements=flexctl.Requirements(max_torque_fraction=1.0))
        >>> c = res.check("max_torque_fraction")
        >>> c.limit, c.unit, c.value == res.max_torque_fraction
        (1.0, '1', True)
        """
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"no check {name!r}; checked: {[c.name for c in self.checks]}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values: every field but ``series``, the checks as dicts.

        Returns
        -------
        dict
            Field name -> value (floats, bools, strings, None, a list of check dicts).

        Examples
        --------
        >>> import flexctl
        >>> arm = flexctl.load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
        >>> red = flexctl.reduce_model(flexctl.modal_analysis(flexctl.build_fe_model(arm)), measure=False)
        >>> K = flexctl.lqg(red.system, ("theta1", "alpha", "tip_deflection"), flexctl.LQGSettings(q_tip=1e5), 1e-3)
        >>> move = flexctl.ManeuverSpec("quintic", (0.0, 0.5), (0.0, 0.0), (0.0, 0.5), duration=0.5, hold=0.5)
        >>> res = flexctl.verify(K, red.system, flexctl.reference(arm, move, 1e-3), (1.0, 0.5), name="reduced",
        ...                      requirements=flexctl.Requirements(max_torque_fraction=1.0))
        >>> import json
        >>> d = json.loads(json.dumps(res.to_dict()))
        >>> d["plant"], d["checks"][0]["name"], "series" in d
        ('reduced', 'no_divergence', False)
        """
        out = {k: v for k, v in self.__dict__.items() if k not in ("series", "checks")}
        out["checks"] = [asdict(c) for c in self.checks]
        return out
