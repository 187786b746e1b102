"""Arm parameters: frozen dataclasses and the design-file loader.

SI units throughout: m, kg, Pa, kg/m^3, kg m^2.
An arm built or changed in Python (:class:`LinkParams`, :class:`ArmParams`, :meth:`ArmParams.with_`)
is checked by the arm file's own rules (:data:`LINK_SCHEMA`, :data:`ARM_SCHEMA`,
:data:`MASSES_SCHEMA`, :func:`slender_error`, :func:`check_fe_size`), each error one line naming the
field; the loader (:func:`arm_from_mapping`) names the file's keys.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from ._validate import (BOUNDARY_CONDITIONS, MASS_MODELS, Check, Field, all_of, bounded, check_budget, check_record,
                        in_range, int_at_least, int_at_most, load_toml, name_check, one_of, positive, read_table)
from .exceptions import DesignError

__all__ = ["LinkParams", "ArmParams", "load_arm", "arm_from_mapping", "ARM_SCHEMA", "LINK_SCHEMA",
           "MASSES_SCHEMA", "fe_coordinates", "check_fe_size", "slender_error", "MASS_MODELS", "BOUNDARY_CONDITIONS"]


@dataclass(frozen=True)
class LinkParams:
    """One uniform Euler-Bernoulli link.

    Attributes
    ----------
    length : float
        Link length L (m), joint axis to joint axis (or tip).
    youngs_modulus : float
        E (Pa).
    density : float
        rho (kg/m^3).
    width : float
        Cross-section dimension out of the plane of bending (m).
    thickness : float
        Cross-section dimension in the plane of bending (m); I = width*thickness^3/12.

    Raises
    ------
    DesignError
        For a value an arm file's ``[link1]`` or ``[link2]`` table does not allow
        (:data:`LINK_SCHEMA`, :func:`slender_error`), naming the field.

    Examples
    --------
    >>> from flexctl.params import LinkParams
    >>> LinkParams(0.5, 70e9, 2700, 0.05, 1e-3).mass          # kg
    0.0675
    """

    length: float
    youngs_modulus: float
    density: float
    width: float
    thickness: float

    def __post_init__(self) -> None:
        values = check_record(self, LINK_SCHEMA, "<LinkParams>")
        if (allowed := slender_error(values["thickness"], values["length"], "length")) is not None:
            raise DesignError("<LinkParams>", "thickness", values["thickness"], allowed)

    @property
    def area(self) -> float:
        """Cross-section area A (m^2)."""
        return self.width * self.thickness

    @property
    def second_moment(self) -> float:
        """Second moment of area I about the bending axis (m^4)."""
        return self.width * self.thickness**3 / 12.0

    @property
    def EI(self) -> float:
        """Bending stiffness E*I (N m^2)."""
        return self.youngs_modulus * self.second_moment

    @property
    def mass_per_length(self) -> float:
        """rho*A (kg/m)."""
        return self.density * self.area

    @property
    def mass(self) -> float:
        """Link mass rho*A*L (kg)."""
        return self.mass_per_length * self.length


@dataclass(frozen=True)
class ArmParams:
    """The two-link planar flexible arm (docs/overview.md, "The arm").

    Attributes
    ----------
    link1, link2 : LinkParams
    elements_per_link : int
        FE elements per link (>= 1); 50 gives 202 generalized coordinates.
    mass : str
        ``"lumped"`` (default, the paper's) or ``"consistent"``.
    rotary_inertia : float
        Lumped-mass rotary inertia factor: each element end carries
        ``rotary_inertia * rho*A*l_e^3/24`` on its rotation (> 0; 1 is the
        inertia of the half element about its end node).
    zeta : float
        Modal damping ratio on every vibration mode.
    hub_inertia : float
        Motor-1 rotor inertia at joint 1 (kg m^2), on theta1.
    joint2_mass : float
        Motor-2 mass at joint 2 (kg), on the joint-2 translation.
    joint2_stator_inertia, joint2_rotor_inertia : float
        Motor-2 inertias (kg m^2): the stator turns with link 1's tip, the rotor
        with link 2's root.
    payload_mass, payload_inertia : float
        Tip payload (kg, kg m^2).
    name : str
        Label used in reports.
    source : str
        The file the arm was loaded from (for messages; not compared).

    Raises
    ------
    DesignError
        For a value an arm file's ``[arm]`` or ``[masses]`` table does not allow
        (:data:`ARM_SCHEMA`, :data:`MASSES_SCHEMA`, :func:`check_fe_size`), naming the field.
    TypeError
        For a link that is not a :class:`LinkParams`.

    Examples
    --------
    >>> import flexctl
    >>> arm = flexctl.load_arm("designs/seed_arm.toml")
    >>> heavier = arm.with_(payload_mass=0.02)        # 20 g at the tip
    >>> arm.with_(mass="hybrid")
    Traceback (most recent call last):
    ...
    flexctl.exceptions.DesignError: <ArmParams>: key 'mass': value 'hybrid': must be one of 'lumped', 'consistent'
    """

    link1: LinkParams
    link2: LinkParams
    elements_per_link: int = 50
    mass: str = "lumped"
    rotary_inertia: float = 1.0
    zeta: float = 0.002
    hub_inertia: float = 0.0
    joint2_mass: float = 0.0
    joint2_stator_inertia: float = 0.0
    joint2_rotor_inertia: float = 0.0
    payload_mass: float = 0.0
    payload_inertia: float = 0.0
    name: str = "arm"
    source: str = field(default="<memory>", compare=False)

    def __post_init__(self) -> None:
        for name in ("link1", "link2"):
            link = getattr(self, name)
            if not isinstance(link, LinkParams):
                raise TypeError(f"<ArmParams>: {name} must be LinkParams, not {type(link).__name__}")
        values = check_record(self, _ARM_FIELDS, "<ArmParams>")
        check_fe_size(values["elements_per_link"], file="<ArmParams>", key="elements_per_link")

    @property
    def links(self) -> tuple[LinkParams, LinkParams]:
        """``(link1, link2)``."""
        return (self.link1, self.link2)

    @property
    def total_link_mass(self) -> float:
        """Mass of both links (kg), without hubs or payload."""
        return self.link1.mass + self.link2.mass

    def with_(self, **changes: Any) -> "ArmParams":
        """A copy with ``changes`` applied (``dataclasses.replace``).

        Parameters
        ----------
        **changes
            New values of fields, e.g. ``payload_mass=0.02`` (kg).

        Returns
        -------
        ArmParams
            A new arm; this one is unchanged.

        Raises
        ------
        TypeError
            For a name that is not a field.
        DesignError
            For a value the arm file does not allow (:class:`ArmParams`).

        Examples
        --------
        >>> import flexctl
        >>> arm = flexctl.load_arm("designs/seed_arm.toml")
        >>> heavier = arm.with_(payload_mass=0.02)        # 20 g at the tip
        >>> heavier.payload_mass, arm.payload_mass, heavier.link1 == arm.link1
        (0.02, 0.0, True)
        """
        return replace(self, **changes)


def _physical(lo: float, hi: float, unit: str, what: str) -> Check:
    """> 0 first (the sign is the common typo), then the physical range of ``what``."""
    return all_of(positive, bounded(lo, hi, unit, lo_open=False, why=what))


def _mass_range(hi: float, unit: str) -> Check:
    return bounded(0.0, hi, unit, lo_open=False, why="a motor or payload of a table-top arm")


# Physical ranges: a laboratory flexible arm, from a 1 mm sliver to a 100 m boom.  The ends are
# where the model (Euler-Bernoulli beams, double precision matrices) stops meaning anything.
LINK_SCHEMA = {
    "length": Field("float", check=_physical(1e-3, 100.0, "m", "a link of 1 mm to 100 m"),
                    doc="link length L (m)"),
    "youngs_modulus": Field("float", check=_physical(1e5, 2e12, "Pa", "from soft polymers to diamond"),
                            doc="Young's modulus E (Pa)"),
    "density": Field("float", check=_physical(10.0, 3e4, "kg/m^3", "from foams to the densest metals"),
                     doc="density rho (kg/m^3)"),
    "width": Field("float", check=_physical(1e-5, 10.0, "m", "a section of 10 um to 10 m"),
                   doc="section width out of the bending plane (m)"),
    "thickness": Field("float", check=_physical(1e-6, 1.0, "m", "a section of 1 um to 1 m"),
                       doc="section thickness in the bending plane (m)"),
}

#: the dense eigen-analysis of the FE model is the largest allocation and longest step of a plant
FE_MAX_ELEMENTS = 1_000_000

ARM_SCHEMA = {
    "name": Field("str", "arm", name_check, doc="label used in reports"),
    "elements_per_link": Field("int", 50, all_of(int_at_least(1), int_at_most(FE_MAX_ELEMENTS)),
                               doc="FE elements per link"),
    "mass": Field("str", "lumped", one_of(*MASS_MODELS), doc="mass model"),
    "rotary_inertia": Field("float", 1.0, _physical(1e-6, 100.0, "", "a factor near 1"),
                            doc="lumped rotary inertia factor on rho*A*le^3/24 per element end"),
    "zeta": Field("float", 0.002, in_range(0.0, 1.0, hi_open=True, why="a damping ratio below critical"),
                  doc="modal damping ratio"),
}

MASSES_SCHEMA = {
    "hub_inertia": Field("float", 0.0, _mass_range(1e3, "kg m^2"), doc="motor-1 rotor inertia (kg m^2)"),
    "joint2_mass": Field("float", 0.0, _mass_range(1e4, "kg"), doc="motor-2 mass at joint 2 (kg)"),
    "joint2_stator_inertia": Field("float", 0.0, _mass_range(1e3, "kg m^2"), doc="motor-2 stator inertia (kg m^2)"),
    "joint2_rotor_inertia": Field("float", 0.0, _mass_range(1e3, "kg m^2"), doc="motor-2 rotor inertia (kg m^2)"),
    "payload_mass": Field("float", 0.0, _mass_range(1e4, "kg"), doc="tip payload mass (kg)"),
    "payload_inertia": Field("float", 0.0, _mass_range(1e3, "kg m^2"), doc="tip payload inertia (kg m^2)"),
}


#: :class:`ArmParams`'s number and text fields, checked as the ``[arm]`` and ``[masses]`` keys of the same names
_ARM_FIELDS = {**ARM_SCHEMA, **MASSES_SCHEMA}


def slender_error(thickness: float, length: float, length_key: str) -> str | None:
    """What a link's ``thickness`` (m) does not allow against its ``length`` (m, the key
    ``length_key`` for the message), or None: a slender Euler-Bernoulli beam.

    Examples
    --------
    >>> from flexctl.params import slender_error
    >>> slender_error(0.1, 0.5, "link1.length")
    'at most a tenth of link1.length = 0.5 m (a slender Euler-Bernoulli beam)'
    """
    if thickness > 0.1 * length:
        return f"at most a tenth of {length_key} = {length:g} m (a slender Euler-Bernoulli beam)"
    return None


def fe_coordinates(elements_per_link: int) -> int:
    """Generalized coordinates of the two-link FE model: 4 per element per link plus the 2 joints."""
    return 4 * int(elements_per_link) + 2


def check_fe_size(elements_per_link: int, *, file: str, key: str) -> None:
    """Resource estimate of the FE model before it is built: the dense eigen-analysis of its
    ``n`` coordinates holds about four ``n x n`` matrices (``32 n^2`` bytes) and takes about
    ``10 n^3`` operations; either over its budget is a :class:`DesignError` naming ``key``."""
    n = fe_coordinates(elements_per_link)
    check_budget(file, key, elements_per_link, f"the dense eigen-analysis of {n} FE coordinates",
                 nbytes=32.0 * n * n, flops=10.0 * float(n) ** 3,
                 allowed="fewer elements per link (50 gives 202 coordinates and converged frequencies)")

_TOP = {
    "arm": Field("table", {}),
    "link1": Field("table"),
    "link2": Field("table"),
    "masses": Field("table", {}),
}


def arm_from_mapping(data: Mapping[str, Any], *, file: str = "<input>") -> ArmParams:
    """Build :class:`ArmParams` from a parsed design-file mapping (validated)."""
    if "design" in data:
        raise DesignError(file, "[design]", "<table>", "this is a controller design; an arm file has "
                          "[arm], [link1], [link2] and [masses] (the design names its arm file in "
                          "[design] plant)")
    top = read_table(data, _TOP, file=file, prefix="")
    arm = read_table(top["arm"], ARM_SCHEMA, file=file, prefix="arm")
    check_fe_size(arm["elements_per_link"], file=file, key="arm.elements_per_link")
    links = {k: read_table(top[k], LINK_SCHEMA, file=file, prefix=k) for k in ("link1", "link2")}
    for k, link in links.items():
        if (allowed := slender_error(link["thickness"], link["length"], f"{k}.length")) is not None:
            raise DesignError(file, f"{k}.thickness", link["thickness"], allowed)
    masses = read_table(top["masses"], MASSES_SCHEMA, file=file, prefix="masses")
    return ArmParams(link1=LinkParams(**links["link1"]), link2=LinkParams(**links["link2"]), source=file, **arm,
                     **masses)


def load_arm(path: str | Path) -> ArmParams:
    """Load and validate an arm design file (TOML).

    Raises
    ------
    DesignError
        Naming the file, key, value and what is allowed.
    """
    return arm_from_mapping(load_toml(path, kind="arm"), file=str(path))
