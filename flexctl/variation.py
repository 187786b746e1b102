"""The plant and maneuver parameters that may vary, and how each is applied.

The one table of them, read by a sweep file's ``[parameters]`` (:mod:`flexctl.sweep`) and by a
design file's ``[uncertainty]`` (:mod:`flexctl.uncertainty`), so that both describe plant
variation the same way.  Every parameter has a unit, a kind (``float`` or ``int``) and a
target.  Arm parameters change the nominal arm (:class:`~flexctl.params.ArmParams`), through
:func:`apply_to_arm`.  Design parameters, which only sweeps vary, change the controller design:
its file's mapping by :func:`flexctl.sweep.spec.apply_to_design_mapping` and the loaded record by
:func:`flexctl.sweep.evaluate.apply_to_spec`.  Those live in the sweep package because they read
the ``[maneuver]`` defaults of :mod:`flexctl.spec`, which imports this module (through
:mod:`flexctl.uncertainty`).  Percent parameters are relative changes of the nominal value:
``link1_E_pct = -10`` is ``E1 * 0.9``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping

from .params import ArmParams

__all__ = ["ParameterInfo", "PARAMETERS", "ARM_PARAMETERS", "DESIGN_PARAMETERS", "LOWER_BOUNDS", "apply_to_arm",
           "arm_to_mapping", "physical_error"]


@dataclass(frozen=True)
class ParameterInfo:
    """One sweepable parameter.

    Attributes
    ----------
    name : str
        Key in the sweep file's ``[parameters]`` table.
    unit : str
        Unit of the sampled value (``"%"`` for relative changes).
    kind : str
        ``"float"`` or ``"int"``.
    target : str
        ``"arm"`` (changes :class:`ArmParams`) or ``"design"`` (changes the
        controller design's measurements or maneuver).
    doc : str
        What the value means.
    """

    name: str
    unit: str
    kind: str
    target: str
    doc: str


def _p(name: str, unit: str, kind: str, target: str, doc: str) -> tuple[str, ParameterInfo]:
    return name, ParameterInfo(name, unit, kind, target, doc)


PARAMETERS: dict[str, ParameterInfo] = dict([
    _p("payload_mass", "kg", "float", "arm", "tip payload mass (replaces the nominal value)"),
    _p("payload_inertia", "kg m^2", "float", "arm", "tip payload inertia (replaces the nominal value)"),
    _p("link1_E_pct", "%", "float", "arm", "change of link 1's Young's modulus E"),
    _p("link2_E_pct", "%", "float", "arm", "change of link 2's Young's modulus E"),
    _p("link1_rho_pct", "%", "float", "arm", "change of link 1's density rho"),
    _p("link2_rho_pct", "%", "float", "arm", "change of link 2's density rho"),
    _p("zeta", "-", "float", "arm", "modal damping ratio of every vibration mode (replaces)"),
    _p("elements_per_link", "-", "int", "arm", "FE elements per link of the truth plant (replaces)"),
    _p("joint2_mass", "kg", "float", "arm", "joint-2 motor mass (replaces the nominal value)"),
    _p("noise_seed", "-", "int", "design", "seed of the measurement noise (replaces measurements.seed)"),
    _p("maneuver_amplitude_pct", "%", "float", "design",
       "change of every joint excursion of the maneuver, relative to its start"),
    _p("maneuver_duration", "s", "float", "design", "duration of the motion (replaces maneuver.duration)"),
])

ARM_PARAMETERS = tuple(k for k, v in PARAMETERS.items() if v.target == "arm")
DESIGN_PARAMETERS = tuple(k for k, v in PARAMETERS.items() if v.target == "design")

#: parameter -> (lower bound, strict) of the values a physical arm and maneuver can take
LOWER_BOUNDS: dict[str, tuple[float, bool]] = {
    "payload_mass": (0.0, False), "payload_inertia": (0.0, False), "joint2_mass": (0.0, False),
    "zeta": (0.0, False), "elements_per_link": (1, False), "noise_seed": (0, False),
    "maneuver_duration": (0.0, True), "link1_E_pct": (-100.0, True), "link2_E_pct": (-100.0, True),
    "link1_rho_pct": (-100.0, True), "link2_rho_pct": (-100.0, True), "maneuver_amplitude_pct": (-100.0, False)}


def physical_error(name: str, value: float) -> str | None:
    """What a physical arm or maneuver does not allow about ``value`` of parameter ``name``
    (negative masses, E <= 0, zeta outside [0, 1)...), or None when it is allowed."""
    if name in LOWER_BOUNDS:
        bound, strict = LOWER_BOUNDS[name]
        if (value <= bound) if strict else (value < bound):
            return f"{name} must be {'>' if strict else '>='} {bound}"
    if name == "zeta" and value >= 1.0:
        return "zeta must be < 1"
    return None


_PCT_LINK = {"link1_E_pct": ("link1", "youngs_modulus"), "link2_E_pct": ("link2", "youngs_modulus"),
             "link1_rho_pct": ("link1", "density"), "link2_rho_pct": ("link2", "density")}
_ARM_FIELD = {"payload_mass": "payload_mass", "payload_inertia": "payload_inertia", "zeta": "zeta",
              "elements_per_link": "elements_per_link", "joint2_mass": "joint2_mass"}


def apply_to_arm(arm: ArmParams, values: Mapping[str, Any]) -> ArmParams:
    """The nominal ``arm`` with the arm parameters among ``values`` applied.

    Parameters
    ----------
    arm : ArmParams
        Nominal arm.
    values : mapping
        Sample values keyed by parameter name; design parameters are ignored.

    Returns
    -------
    ArmParams
        A new value (the nominal one is unchanged); its ``name`` is the nominal one.
    """
    changes: dict[str, Any] = {}
    links = {"link1": arm.link1, "link2": arm.link2}
    for name, value in values.items():
        if name in _PCT_LINK:
            link, attr = _PCT_LINK[name]
            links[link] = replace(links[link], **{attr: getattr(links[link], attr) * (1.0 + value / 100.0)})
        elif name in _ARM_FIELD:
            changes[_ARM_FIELD[name]] = int(value) if PARAMETERS[name].kind == "int" else float(value)
    return replace(arm, link1=links["link1"], link2=links["link2"], **changes)


def arm_to_mapping(arm: ArmParams) -> dict[str, Any]:
    """The arm as a design-file mapping (the inverse of :func:`flexctl.params.arm_from_mapping`)."""
    def link(lp: Any) -> dict[str, float]:
        return {"length": lp.length, "youngs_modulus": lp.youngs_modulus, "density": lp.density,
                "width": lp.width, "thickness": lp.thickness}

    return {
        "arm": {"name": arm.name, "elements_per_link": arm.elements_per_link, "mass": arm.mass,
                "rotary_inertia": arm.rotary_inertia, "zeta": arm.zeta},
        "link1": link(arm.link1),
        "link2": link(arm.link2),
        "masses": {"hub_inertia": arm.hub_inertia, "joint2_mass": arm.joint2_mass,
                   "joint2_stator_inertia": arm.joint2_stator_inertia,
                   "joint2_rotor_inertia": arm.joint2_rotor_inertia,
                   "payload_mass": arm.payload_mass, "payload_inertia": arm.payload_inertia},
    }
