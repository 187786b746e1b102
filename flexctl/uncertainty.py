"""Uncertainty sets of controller design files: the ``[uncertainty]`` table and its scenarios.

A design states which plant parameters of its arm vary and over what range, with the
parameters (names, units, how each changes the arm) of :mod:`flexctl.variation`, so
that a sweep file and a design file describe plant variation the same way::

    [uncertainty]
    samples = 8              # seeded interior points, in addition to every vertex of the box
    seed = 1
    nonlinear_worst = 2      # worst interior scenarios of the linear pass also run on the nonlinear plant
    map = [5, 5]             # payload x stiffness heat-map grid (full linear plant)

    [uncertainty.payload_mass]
    range = [0.0, 0.050]     # kg
    known = true             # the feed-forward is computed with each scenario's payload

    [uncertainty.link1_E_pct]
    range = [-15.0, 15.0]    # % of the nominal Young's modulus

A design may declare a second, harder set in a ``[stress]`` table of the same schema (no
``map``): it is reported, never judged (no requirement reads it), so that a design states how far
beyond its declared set it still holds.  Its scenarios are the :func:`scenario_set` of the table,
run by the same scenario verification (:func:`flexctl.verification.scenarios.verify_scenarios`,
``which="stress"``): every scenario on the full linear plant, the ``nonlinear_worst`` scenarios
with the least requirement margin there (vertices or not) also on the nonlinear plant, no heat map::

    [stress]                 # payload unknown to the feed-forward
    samples = 8
    seed = 1

    [stress.payload_mass]
    range = [0.0, 0.020]
    known = false

The scenario set is every vertex of the box (in the order of
:data:`~flexctl.variation.PARAMETERS`, the first parameter varying slowest), then
``samples`` points drawn uniformly inside it from ``numpy.random.default_rng(seed)``: the
same file always gives the same scenarios, numbered from 0.

``known`` (default false) means the rigid feed-forward is computed on the arm with that
parameter's scenario value (the rigid model reads the masses and densities, so it matters
for the payload, the joint-2 motor mass and the densities); an unknown parameter leaves the
feed-forward on the nominal arm.  The controller is the one synthesized on the nominal
design model in every scenario: none of the synthesis modules takes a scenario's parameters.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

import numpy as np

from ._validate import Field, check_budget, int_at_least, read_table
from .exceptions import DesignError
from .variation import PARAMETERS, apply_to_arm, arm_to_mapping, physical_error

if TYPE_CHECKING:
    from .params import ArmParams

__all__ = ["UncertainParameter", "UncertaintySpec", "Scenario", "UNCERTAINTY_SCHEMA", "UNCERTAIN_PARAMETERS",
           "uncertainty_from_mapping", "scenario_set", "map_scenarios", "scenario_arm", "feedforward_arm",
           "format_value", "STIFFNESS_PARAMETERS"]

#: plant parameters an ``[uncertainty]`` table may vary: the sweep's arm parameters except the mesh
UNCERTAIN_PARAMETERS = tuple(k for k, v in PARAMETERS.items() if v.target == "arm" and v.kind == "float")

#: the link stiffness parameters, varied together along the heat map's stiffness axis
STIFFNESS_PARAMETERS = ("link1_E_pct", "link2_E_pct")

UNCERTAINTY_SCHEMA = {
    "samples": Field("int", 8, int_at_least(0), doc="seeded interior points in addition to the vertices"),
    "seed": Field("int", 1, int_at_least(0), doc="seed of the interior points"),
    "nonlinear_worst": Field("int", 2, int_at_least(0),
                             doc="worst interior scenarios of the linear pass also run on the nonlinear plant"),
    "map": Field("list[float]", (5.0, 5.0), doc="payload x stiffness heat-map grid points [payload, stiffness]"),
}
PARAMETER_SCHEMA = {
    "range": Field("list[float]", doc="[low, high] in the parameter's unit"),
    "known": Field("bool", False, doc="the feed-forward is given each scenario's value"),
}


@dataclass(frozen=True)
class UncertainParameter:
    """One varied parameter: ``[low, high]`` in its unit (:data:`PARAMETERS`), known to the feed-forward."""

    name: str
    low: float
    high: float
    known: bool = False

    @property
    def unit(self) -> str:
        return PARAMETERS[self.name].unit


@dataclass(frozen=True)
class UncertaintySpec:
    """A validated ``[uncertainty]`` table (module docstring)."""

    parameters: tuple[UncertainParameter, ...]
    samples: int = 8
    seed: int = 1
    nonlinear_worst: int = 2
    map_points: tuple[int, int] = (5, 5)

    def parameter(self, name: str) -> UncertainParameter | None:
        return next((p for p in self.parameters if p.name == name), None)

    @property
    def n_vertices(self) -> int:
        return 2 ** len(self.parameters)


@dataclass(frozen=True)
class Scenario:
    """One plant of the set: ``values`` keyed by parameter name (the parameters' units).

    ``index`` is its number in the set (``flexctl verify DESIGN --scenario INDEX``), -1 for
    the heat-map grid points; ``kind`` is ``vertex``, ``interior``, ``map`` or ``given``.
    """

    index: int
    kind: str
    values: Mapping[str, float]

    def label(self) -> str:
        return ", ".join(f"{k} = {format_value(k, v)}" for k, v in self.values.items())


def format_value(name: str, v: float) -> str:
    """A parameter value as the report shows it: masses in g, percent changes signed."""
    if name in ("payload_mass", "joint2_mass"):
        return f"{1e3 * v:.4g} g"
    unit = PARAMETERS[name].unit
    return f"{v:+.4g} %" if unit == "%" else f"{v:.4g}" + ("" if unit == "-" else f" {unit}")


def uncertainty_from_mapping(table: object, arm: ArmParams, *, file: str,
                             prefix: str = "uncertainty", heat_map: bool = True) -> UncertaintySpec:
    """Validate an ``[uncertainty]`` or ``[stress]`` table (``prefix``, module docstring) for the
    nominal ``arm``; ``heat_map=False`` for a set that has none (``[stress]``: no ``map`` key).

    Raises :class:`DesignError` naming the file, key, value and what is allowed: an unknown
    parameter, a range that is not ``[low, high]`` with ``high > low``, or one that reaches a
    non-physical arm (negative mass, E <= 0, damping outside [0, 1)); a ``map`` when
    ``heat_map`` is False.
    """
    if not isinstance(table, Mapping):
        raise DesignError(file, prefix, table, "must be a table")
    if not heat_map and "map" in table:
        raise DesignError(file, f"{prefix}.map", table["map"],
                          f"no map key in [{prefix}]: this set has no heat map (only [uncertainty] has one)")
    settings = {k: v for k, v in table.items() if not isinstance(v, Mapping)}
    spec = read_table(settings, UNCERTAINTY_SCHEMA, file=file, prefix=prefix)
    params = []
    for name, sub in table.items():
        if not isinstance(sub, Mapping):
            continue
        key = f"{prefix}.{name}"
        if name not in UNCERTAIN_PARAMETERS:
            raise DesignError(file, key, "<table>", "unknown parameter; allowed: " + ", ".join(UNCERTAIN_PARAMETERS))
        t = read_table(sub, PARAMETER_SCHEMA, file=file, prefix=key)
        lo_hi = t["range"]
        if len(lo_hi) != 2 or not lo_hi[1] > lo_hi[0]:
            raise DesignError(file, f"{key}.range", list(sub["range"]),
                              f"two values [low, high] with high > low ({PARAMETERS[name].unit})")
        for v in lo_hi:
            msg = physical_error(name, v)
            if msg is not None:
                raise DesignError(file, f"{key}.range", list(sub["range"]), msg)
        params.append(UncertainParameter(name, lo_hi[0], lo_hi[1], t["known"]))
    if not params:
        raise DesignError(file, prefix, "<no parameter>",
                          f"vary at least one parameter, e.g. [{prefix}.payload_mass]; allowed: "
                          + ", ".join(UNCERTAIN_PARAMETERS))
    grid = spec["map"]
    if len(grid) != 2 or any(g != int(g) or g < 2 for g in grid):
        raise DesignError(file, f"{prefix}.map", list(table.get("map", grid)),
                          "two whole numbers >= 2: [payload points, stiffness points]")
    order = {n: i for i, n in enumerate(PARAMETERS)}
    params.sort(key=lambda p: order[p.name])
    unc = UncertaintySpec(parameters=tuple(params), samples=spec["samples"], seed=spec["seed"],
                          nonlinear_worst=spec["nonlinear_worst"], map_points=(int(grid[0]), int(grid[1])))
    n_runs = 2 ** len(params) + unc.samples + (unc.map_points[0] * unc.map_points[1] if heat_map else 0)
    check_budget(file, f"{prefix}.samples", unc.samples,
                 f"{2 ** len(params)} vertices, {unc.samples} interior points"
                 + (f" and the {unc.map_points[0]} x {unc.map_points[1]} heat-map grid" if heat_map else ""),
                 runs=n_runs, runs_name="scenarios", allowed="fewer interior points or heat-map points")
    _check_arms(unc, arm, file, prefix)
    return unc


def _check_arms(unc: UncertaintySpec, arm: ArmParams, file: str, prefix: str) -> None:
    """Every vertex must give an arm the parameter loader accepts (e.g. a payload replacing a
    nominal one, percent changes on a link)."""
    from .params import arm_from_mapping

    for p in unc.parameters:
        for v in (p.low, p.high):
            try:
                arm_from_mapping(arm_to_mapping(apply_to_arm(arm, {p.name: v})), file=file)
            except DesignError as exc:
                raise DesignError(file, f"{prefix}.{p.name}.range", [p.low, p.high],
                                  f"gives a non-physical arm at {v}: {exc.allowed}") from None


def scenario_set(unc: UncertaintySpec) -> tuple[Scenario, ...]:
    """Every vertex of the box, then ``unc.samples`` seeded interior points (module docstring)."""
    names = [p.name for p in unc.parameters]
    out = [Scenario(i, "vertex", dict(zip(names, corner)))
           for i, corner in enumerate(itertools.product(*[(p.low, p.high) for p in unc.parameters]))]
    rng = np.random.default_rng(unc.seed)
    lo = np.array([p.low for p in unc.parameters])
    hi = np.array([p.high for p in unc.parameters])
    for j, u in enumerate(rng.random((unc.samples, len(names)))):
        out.append(Scenario(len(out), "interior", dict(zip(names, (lo + u * (hi - lo)).tolist()))))
    return tuple(out)


def map_scenarios(unc: UncertaintySpec, arm: ArmParams) -> tuple[tuple[float, ...], tuple[float, ...], tuple[Scenario, ...]]:
    """The payload x stiffness grid of the heat maps: ``(payloads, stiffness_pct, scenarios)``.

    Payload over its range (the nominal payload when it is not varied), both links' E changed
    together over the range of the stiffness parameters the table varies (their common part);
    the other varied parameters stay at their nominal value.  Scenarios row-major: stiffness
    outer, payload inner.  Empty when the table varies neither payload nor stiffness.
    """
    pay = unc.parameter("payload_mass")
    stiff = [unc.parameter(n) for n in STIFFNESS_PARAMETERS if unc.parameter(n) is not None]
    if pay is None and not stiff:
        return (), (), ()
    n_p, n_e = unc.map_points
    payloads = tuple(np.linspace(pay.low, pay.high, n_p).tolist()) if pay is not None else (arm.payload_mass,)
    if stiff:
        lo, hi = max(p.low for p in stiff), min(p.high for p in stiff)
        if not hi > lo:
            lo, hi = stiff[0].low, stiff[0].high
            stiff = stiff[:1]
        pct = tuple(np.linspace(lo, hi, n_e).tolist())
    else:
        pct = (0.0,)
    out = []
    for e in pct:
        for m in payloads:
            v: dict[str, float] = {}
            if pay is not None:
                v["payload_mass"] = m
            for p in stiff:
                v[p.name] = e
            out.append(Scenario(-1, "map", v))
    return payloads, pct, tuple(out)


def scenario_arm(arm: ArmParams, scenario: Scenario) -> ArmParams:
    """The nominal ``arm`` with the scenario's values applied (the plant of the scenario)."""
    return apply_to_arm(arm, scenario.values)


def feedforward_arm(arm: ArmParams, unc: UncertaintySpec | None, scenario: Scenario) -> ArmParams:
    """The arm the rigid feed-forward is computed on: the nominal ``arm`` with the scenario's
    values of the parameters declared ``known``."""
    known = {k: v for k, v in scenario.values.items()
             if unc is not None and (p := unc.parameter(k)) is not None and p.known}
    return apply_to_arm(arm, known) if known else arm
