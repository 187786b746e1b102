"""Sweep files (TOML): validated like the design files.

```toml
[sweep]
name = "payload"            # label of the report and its default results folder sweeps/<name> (no / or \\)
design = "lqg.toml"         # controller design file ([design] table), relative to this file
# designs = ["lqg.toml", "hinf.toml"]   # or several: every sample is verified with each, and
#                                       # passes when every design passes
seed = 2026                 # samples are reproducible from it
samples = 40                # random draws (per grid point when grids are given)
plants = ["nonlinear", "linear"]   # plants each sample is verified on
worst = 5                   # worst samples listed in the report
feedforward = "nominal"     # rigid feed-forward from the nominal arm | "sample": from each sample's arm

[parameters.payload_mass]   # one table per varied parameter (see PARAMETERS)
distribution = "uniform"    # uniform | normal | grid | choice
low = 0.0
high = 0.05
```

* ``uniform``: ``low``, ``high`` (integers drawn in ``[low, high]`` inclusive for int parameters);
* ``normal``: ``mean``, ``std`` and optional truncation ``low``, ``high`` (float parameters only;
  without ``low`` the draws are truncated at the parameter's physical bound: masses >= 0, E > 0...);
  the truncation must keep at least 1 % of the distribution's draws;
* ``grid``: ``values = [...]`` (at least 2, distinct), or ``low``, ``high``, ``count`` (``count >= 2``,
  ``numpy.linspace``); every grid point is combined with every other grid's (Cartesian product) and
  with ``samples`` random draws;
* ``choice``: ``values = [...]`` (distinct), one drawn at random (equal probabilities) per sample.

Each end of a range (every value of a grid or choice, ``low`` and ``high`` as written) must be a
value the arm file or design file itself allows: an arm parameter applied to the arm must pass the
arm file's checks (its physical ranges, the FE size budget), a design parameter applied to each
design must pass the design file's (the run's length and budgets, the maneuver's angles).
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._validate import (RUN_BUDGET, Field, _shown, all_of, check_budget, folder_name_check, int_at_least, int_at_most,
                         load_named_file, load_toml, name_check, nonnegative, one_of, positive, read_table)
from ..design import design_from_mapping
from ..exceptions import DesignError
from ..spec import MANEUVER_SCHEMA
from ..variation import LOWER_BOUNDS, PARAMETERS, apply_to_arm, physical_error

__all__ = ["Distribution", "SweepSpec", "load_sweep", "sweep_from_mapping", "code_fingerprint",
           "apply_to_design_mapping", "DISTRIBUTIONS", "PLANTS"]

DISTRIBUTIONS = ("uniform", "normal", "grid", "choice")
PLANTS = ("reduced", "linear", "nonlinear")


def _maneuver_value(maneuver: Mapping[str, Any], key: str) -> Any:
    """The value of ``[maneuver]`` key ``key`` a design runs: the file's, or the schema's default."""
    return maneuver.get(key, MANEUVER_SCHEMA[key].default)


def apply_to_design_mapping(design: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of a controller design-file mapping with the design parameters applied.

    The maneuver amplitude scales each joint's excursion from its first value:
    ``theta_k -> theta_0 + (1 + p/100) (theta_k - theta_0)`` for ``theta1_deg`` and
    ``theta2_deg``; the duration replaces ``duration``.  A key the design leaves out is the
    value it runs, the ``[maneuver]`` default (:data:`flexctl.spec.MANEUVER_SCHEMA`), and is
    changed and written as such: the file a sample writes runs what
    :func:`flexctl.sweep.evaluate.apply_to_spec` makes of the loaded design.  Arm parameters are
    ignored (they go into the arm file).
    """
    out = copy.deepcopy(dict(design))
    for name, value in values.items():
        if name == "noise_seed":
            out.setdefault("measurements", {})["seed"] = int(value)
        elif name == "maneuver_duration":
            man = out.setdefault("maneuver", {})
            old = float(_maneuver_value(man, "duration"))
            man["duration"] = float(value)
            if "times" in man and _maneuver_value(man, "kind") == "waypoints":    # the times scale with the motion
                man["times"] = [t * float(value) / old for t in man["times"]]
        elif name == "maneuver_amplitude_pct":
            man = out.setdefault("maneuver", {})
            scale = 1.0 + value / 100.0
            for key in ("theta1_deg", "theta2_deg"):
                path = list(_maneuver_value(man, key))
                man[key] = [path[0] + scale * (v - path[0]) for v in path]
    return out


@dataclass(frozen=True)
class Distribution:
    """How one parameter is drawn.

    Attributes
    ----------
    parameter : str
        Parameter name (a key of :data:`~flexctl.variation.PARAMETERS`).
    kind : str
        ``"uniform"``, ``"normal"``, ``"grid"`` or ``"choice"``.
    low, high : float or None
        Bounds (uniform; optional truncation of normal; grid by count).
    mean, std : float or None
        Normal distribution.
    values : tuple or None
        Grid points or choices (int parameters: integers).
    """

    parameter: str
    kind: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple[Any, ...] | None = None

    @property
    def is_grid(self) -> bool:
        return self.kind == "grid"

    @property
    def is_int(self) -> bool:
        return PARAMETERS[self.parameter].kind == "int"

    def draw(self, rng: np.random.Generator) -> Any:
        """One random value (not for grids)."""
        if self.kind == "uniform":
            if self.is_int:
                return int(rng.integers(int(self.low), int(self.high), endpoint=True))
            return float(rng.uniform(self.low, self.high))
        if self.kind == "normal":
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            for _ in range(10_000):
                v = float(rng.normal(self.mean, self.std))
                if lo <= v <= hi:
                    return v
            raise DesignError(None, f"parameters.{self.parameter}", (self.low, self.high),
                              "truncation bounds reject almost every draw of the normal distribution")
        if self.kind == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        raise AssertionError("grid values are enumerated, not drawn")  # programming error

    def to_dict(self) -> dict[str, Any]:
        d = {"parameter": self.parameter, "distribution": self.kind}
        for k in ("low", "high", "mean", "std"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        if self.values is not None:
            d["values"] = list(self.values)
        return d


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file.

    Attributes
    ----------
    name : str
    file : str
        The sweep file (``"<memory>"`` when built from a mapping).
    design : Path
        The (first) controller design file (resolved).
    seed : int
    samples : int
        Random draws per grid point.
    plants : tuple of str
        Plants each sample is verified on (``reduced``, ``linear``, ``nonlinear``).
    worst : int
        Number of worst samples listed in the report.
    feedforward : str
        ``"nominal"`` (the controller's feed-forward knows only the nominal arm) or
        ``"sample"`` (recomputed on each sample's arm).
    distributions : tuple of Distribution
        Sorted by parameter name.
    """

    name: str
    file: str
    design: Path
    seed: int
    samples: int
    plants: tuple[str, ...]
    worst: int
    distributions: tuple[Distribution, ...]
    feedforward: str = "nominal"
    designs: tuple[Path, ...] = ()

    def __post_init__(self) -> None:
        if not self.designs:
            object.__setattr__(self, "designs", (self.design,))

    @property
    def parameters(self) -> tuple[str, ...]:
        return tuple(d.parameter for d in self.distributions)

    @property
    def n_grid_points(self) -> int:
        return int(np.prod([len(d.values) for d in self.distributions if d.is_grid], dtype=int))

    @property
    def n_samples(self) -> int:
        """Samples drawn before removing duplicates: ``samples * grid points``."""
        return self.samples * self.n_grid_points

    def fingerprint(self) -> str:
        """Hash of everything that defines a sample's result except the sample count.

        Covers the seed, plants, distributions and the text of the design and arm files;
        a results folder may be resumed (or extended with more samples) only under the
        same fingerprint.
        """
        texts = []
        for design in self.designs:
            texts.append(design.read_text(encoding="utf-8"))
            plant = load_toml(design).get("design", {}).get("plant")
            if isinstance(plant, str) and (design.parent / plant).is_file():
                texts.append((design.parent / plant).read_text(encoding="utf-8"))
        payload = {"seed": self.seed, "plants": list(self.plants), "feedforward": self.feedforward,
                   "distributions": [d.to_dict() for d in self.distributions], "files": texts}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


#: flexctl sources that cannot change a sample's row (writing, plotting, command line)
_NOT_COMPUTATION = ("cli/", "report/", "sweep/report.py", "sweep/figures.py", "_progress.py",
                    "sweep/summary.py", "sweep/files.py")


def code_fingerprint(extra: tuple[str | Path, ...] = ()) -> str:
    """SHA-256 (16 hex digits) of the flexctl sources that compute a row, plus ``extra`` files.

    Everything under the package except the report, plotting and command-line modules;
    ``extra`` adds, e.g., the file of a custom evaluation.  A results folder resumed under
    another code fingerprint would mix rows computed by different code.
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    files = [(p.relative_to(root).as_posix(), p) for p in sorted(root.rglob("*.py"))]
    files += [(f"extra:{Path(e).name}", Path(e)) for e in extra]
    for rel, path in files:
        if rel.startswith(_NOT_COMPUTATION):
            continue
        h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


_TOP = {"sweep": Field("table"), "parameters": Field("table")}

_SWEEP = {
    "name": Field("str", "sweep", all_of(name_check, folder_name_check),
                  doc="label of the report and name of its default results folder sweeps/<name>"),
    "design": Field("str", None, doc="controller design file, relative to the sweep file"),
    "designs": Field("list[str]", None, doc="several controller design files (instead of design)"),
    "seed": Field("int", 0, nonnegative, doc="seed of the sample draws"),
    "samples": Field("int", 1, all_of(int_at_least(1), int_at_most(RUN_BUDGET)), doc="random draws per grid point"),
    "plants": Field("list[str]", ("nonlinear", "linear"), one_of(*PLANTS), doc="plants verified per sample"),
    "worst": Field("int", 5, int_at_least(0), doc="worst samples listed in the report"),
    "feedforward": Field("str", "nominal", one_of("nominal", "sample"),
                         doc="rigid feed-forward from the nominal arm or from each sample's arm"),
}

_KIND = {"distribution": Field("str", check=one_of(*DISTRIBUTIONS))}


def _schema(kind: str) -> dict[str, Field]:
    f = {"distribution": _KIND["distribution"]}
    if kind == "uniform":
        f |= {"low": Field("float"), "high": Field("float")}
    elif kind == "normal":
        f |= {"mean": Field("float"), "std": Field("float", check=positive),
              "low": Field("float", None), "high": Field("float", None)}
    elif kind == "grid":
        f |= {"values": Field("list[float]", None), "low": Field("float", None),
              "high": Field("float", None),
              "count": Field("int", None, all_of(int_at_least(2), int_at_most(RUN_BUDGET)))}
    else:
        f |= {"values": Field("list[float]")}
    return f


def _distribution(name: str, table: Any, file: str) -> Distribution:
    key = f"parameters.{name}"
    if name not in PARAMETERS:
        raise DesignError(file, key, _shown(table), "unknown parameter; allowed: " + ", ".join(PARAMETERS))
    if not isinstance(table, Mapping):
        raise DesignError(file, key, _shown(table), "must be a table with a distribution key")
    if "distribution" not in table:
        raise DesignError(file, f"{key}.distribution", "<missing>",
                          "required: one of " + ", ".join(repr(k) for k in DISTRIBUTIONS))
    kind = read_table({"distribution": table["distribution"]}, _KIND, file=file, prefix=key)["distribution"]
    t = read_table(table, _schema(kind), file=file, prefix=key)
    info = PARAMETERS[name]
    is_int = info.kind == "int"

    def need_int(k: str, v: Any) -> None:
        if is_int and (not isinstance(v, int) or isinstance(v, bool)):
            raise DesignError(file, f"{key}.{k}", v, f"{name} is an integer parameter: must be whole numbers")

    raw = table
    if kind == "uniform":
        need_int("low", raw["low"])
        need_int("high", raw["high"])
        if not t["high"] > t["low"]:
            raise DesignError(file, f"{key}.high", raw["high"], f"must be > low ({raw['low']})")
        d = Distribution(name, kind, low=t["low"], high=t["high"])
    elif kind == "normal":
        if is_int:
            raise DesignError(file, f"{key}.distribution", kind,
                              f"{name} is an integer parameter: use uniform, grid or choice")
        lo, hi = t["low"], t["high"]
        if lo is not None and hi is not None and not hi > lo:
            raise DesignError(file, f"{key}.high", hi, f"must be > low ({lo})")
        if lo is None and name in _LOWER:   # truncated at the physical bound (payload >= 0, E > 0...)
            bound, strict = _LOWER[name]
            lo = float(np.nextafter(bound, math.inf)) if strict else float(bound)
        if hi is None and name == "zeta":
            hi = float(np.nextafter(1.0, 0.0))
        _check_truncation(file, key, t["mean"], t["std"], lo, hi)
        d = Distribution(name, kind, low=lo, high=hi, mean=t["mean"], std=t["std"])
    elif kind == "grid":
        by_values = t["values"] is not None
        by_count = any(t[k] is not None for k in ("low", "high", "count"))
        if by_values == by_count:
            raise DesignError(file, key, dict(raw), "give either values = [...] or low, high and count")
        if by_values:
            vals = tuple(raw["values"])
            for v in vals:
                need_int("values", v)
        else:
            for k in ("low", "high", "count"):
                if t[k] is None:
                    raise DesignError(file, f"{key}.{k}", "<missing>", "required with a grid by count")
            if not t["high"] > t["low"]:
                raise DesignError(file, f"{key}.high", raw["high"], f"must be > low ({raw['low']})")
            vals = tuple(float(v) for v in np.linspace(t["low"], t["high"], t["count"]))
            if is_int:
                raise DesignError(file, key, dict(raw), f"{name} is an integer parameter: give values = [...]")
        if len(vals) < 2:               # as count >= 2
            raise DesignError(file, f"{key}.values", list(vals), "at least 2 values for a grid (as count >= 2); "
                              "a value every sample takes belongs in the arm or design file")
        _check_distinct(file, key, vals)
        d = Distribution(name, kind, values=tuple(int(v) if is_int else float(v) for v in vals))
    else:
        vals = tuple(raw["values"])
        for v in vals:
            need_int("values", v)
        _check_distinct(file, key, vals)
        d = Distribution(name, kind, values=tuple(int(v) if is_int else float(v) for v in vals))
    _check_physical(d, file, key)
    return d


def _check_distinct(file: str, key: str, values: tuple[Any, ...]) -> None:
    """Refuse a value a grid or choice lists twice (a grid would run its points twice, a choice
    would draw it more often than the others), naming the first one repeated."""
    seen: set[Any] = set()
    for v in values:
        if v in seen:
            raise DesignError(file, f"{key}.values", v, "distinct values (this one is listed more than once)")
        seen.add(v)


#: least share of a truncated normal distribution's draws inside its bounds (the draws are retried
#: up to 10 000 times per sample: at 1 % every sample is drawn)
_MIN_TRUNCATED_SHARE = 0.01


def _check_truncation(file: str, key: str, mean: float, std: float, lo: float | None, hi: float | None) -> None:
    """Refuse a normal distribution whose truncation ``[lo, hi]`` (the file's, or the parameter's
    physical bound) keeps less than :data:`_MIN_TRUNCATED_SHARE` of its draws."""
    def cdf(x: float | None, default: float) -> float:
        return default if x is None else 0.5 * math.erfc(-(x - mean) / (std * math.sqrt(2.0)))

    share = cdf(hi, 1.0) - cdf(lo, 0.0)
    if share < _MIN_TRUNCATED_SHARE:
        bounds = f"[{'-inf' if lo is None else format(lo, 'g')}, {'inf' if hi is None else format(hi, 'g')}]"
        raise DesignError(file, f"{key}.mean", mean,
                          f"a mean that leaves at least {100 * _MIN_TRUNCATED_SHARE:g} % of the draws (std {std:g}) "
                          f"within the truncation {bounds} (it leaves {100 * share:.2g} %)")


def _check_physical(d: Distribution, file: str, key: str) -> None:
    """Reject ranges that reach unphysical values (negative masses, E <= 0, zeta >= 1...)."""
    vals = list(d.values) if d.values is not None else [v for v in (d.low, d.high) if v is not None]
    for v in vals:
        msg = physical_error(d.parameter, v)
        if msg is not None:
            raise DesignError(file, key, v, msg)


#: parameter -> (lower bound, strict)
_LOWER = LOWER_BOUNDS

def _check_ends(d: Distribution, raw: Mapping[str, Any], designs: list[tuple[Path, Mapping[str, Any], Any]],
                file: str) -> None:
    """The ends of a range as each design runs them: the design's arm with the end applied (an
    :class:`~flexctl.params.ArmParams` holds the arm file's rules: physical ranges, the FE size
    budget), or the design file validated with it applied (the run's length and budgets, the
    maneuver's angles), as a sample applies it.  The ends are the values, or ``low`` and ``high`` as
    written (a normal distribution without them is left to its draws)."""
    ends = list(d.values) if d.values is not None else [raw[k] for k in ("low", "high") if k in raw]
    on_arm = PARAMETERS[d.parameter].target == "arm"
    for v in sorted(set(ends)):
        for path, data, spec in designs:
            where = Path(spec.plant_file) if on_arm else path
            try:
                if on_arm:                  # an ArmParams checks its fields by the arm file's rules
                    apply_to_arm(spec.arm, {d.parameter: v})
                else:
                    design_from_mapping(apply_to_design_mapping(data, {d.parameter: v}), file=str(path),
                                        base=path.parent)
            except DesignError as exc:
                raise DesignError(file, f"parameters.{d.parameter}", v, f"within what {where} allows: at "
                                  f"{d.parameter} = {v:g} its key '{exc.key}' would be {_shown(exc.value)!r}: "
                                  f"{exc.allowed}") from None


def sweep_from_mapping(data: Mapping[str, Any], *, file: str = "<memory>", base: Path | None = None) -> SweepSpec:
    """Build a :class:`SweepSpec` from a parsed sweep-file mapping (validated).

    ``base`` is the folder the design path is relative to (the sweep file's folder).
    """
    top = read_table(data, _TOP, file=file, prefix="")
    s = read_table(top["sweep"], _SWEEP, file=file, prefix="sweep")
    params = top["parameters"]
    if not params:
        raise DesignError(file, "parameters", {}, "vary at least one parameter; allowed: " + ", ".join(PARAMETERS))
    dists = tuple(_distribution(name, params[name], file) for name in sorted(params))
    if (s["design"] is None) == (s["designs"] is None):
        raise DesignError(file, "sweep.design", s["design"] or "<missing>",
                          "give exactly one of design = \"file.toml\" or designs = [\"a.toml\", ...]")
    key, names = ("sweep.design", (s["design"],)) if s["design"] is not None else ("sweep.designs", s["designs"])
    designs, loaded = [], []
    for name in names:
        path = (base or Path(".")) / name
        if not path.is_file():
            why = "is a folder" if path.is_dir() else "not found"
            raise DesignError(file, key, name, f"must name an existing design file ({path} {why})")
        # a file of another kind names this key; an error inside the design names the design file
        data = load_named_file(path, "design", file=file, key=key, written=name)
        loaded.append((path, data, design_from_mapping(data, file=str(path), base=path.parent)))
        designs.append(path.resolve())
    if len(set(designs)) != len(designs):
        raise DesignError(file, key, list(names), "each design file at most once")
    for d in dists:
        _check_ends(d, params[d.parameter], loaded, file)
    design = designs[0]
    plants = tuple(dict.fromkeys(s["plants"]))
    spec = SweepSpec(name=s["name"], file=file, design=design, designs=tuple(designs), seed=s["seed"],
                     samples=s["samples"],
                     plants=plants, worst=s["worst"], distributions=dists, feedforward=s["feedforward"])
    check_budget(file, "sweep.samples", s["samples"], f"{s['samples']} draws at each of {spec.n_grid_points} grid "
                 "points", runs=spec.n_samples, allowed="fewer samples or grid points")
    return spec


def load_sweep(path: str | Path) -> SweepSpec:
    """Load and validate a sweep file (TOML).

    Raises
    ------
    DesignError
        Naming the file, key, value and what is allowed.
    """
    p = Path(path)
    return sweep_from_mapping(load_toml(p, kind="sweep"), file=str(path), base=p.parent)
