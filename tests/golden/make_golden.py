"""Regenerate ``tests/golden/metrics.json``: the verification summaries of every shipped
controller design on the reduced, full linear and full nonlinear plants.

Run from the repository root, with the code whose results are to be kept::

    python3 tests/golden/make_golden.py

``tests/test_golden.py`` recomputes the same summaries with :func:`summaries` and compares
them with the stored ones (:func:`differences`: relative 1e-12, strings and booleans exactly),
leaving out the keys that time the machine (:func:`is_timing`).  The file records the commit,
the date, the flexctl version and this command.

``python3 tests/golden/make_golden.py --eigen "reason"`` recomputes only the fields of the
closed-loop eigen-analysis (:func:`eigen_fields`: ``metrics.closed_loop`` and the
``closed_loop_stable`` and ``min_damping`` checks of each plant) after a change of that
computation alone: every other value must still equal the stored one (:func:`differences`), every
eigen-analysis field must keep its strings, booleans and whole numbers and move its numbers by at
most ``EIGEN_CHANGE_LIMIT`` (relative), else nothing is written and the command exits 1.  The file
keeps its provenance and adds, under ``recomputed``, the commit, date, reason, fields and the
largest change.

``python3 tests/golden/make_golden.py --design NAME "reason"`` recomputes the whole entry of one
design whose results change on purpose (a retuned design file, or a plant that now runs a
diverging loop further): the other designs are not recomputed, and the
file adds, under ``recomputed``, the design, the SHA-256 of its file, the commit, date and reason.

Machines.  The values are reproducible to the bit only on a machine whose arithmetic is the same:
the processor (model and features, which choose the SIMD code paths of the BLAS, of Clarabel's
KKT solver and of numba's kernels), the BLAS libraries (kernel and version) and the numerical
libraries' versions, recorded per design under ``machines`` (:func:`machine`).  On another one
the same computation rounds differently, and each design's values are compared at
:data:`CROSS_MACHINE_RTOL` or :data:`CROSS_MACHINE_ATOL` instead of :data:`RTOL`.

Controllers from an SDP.  An H-infinity controller is built from the LMI solution at which the
interior-point solver stops (a relative gap of ``[hinf] gamma_tol``), and that point moves with
the rounding far more than the values downstream of a Riccati equation: a different BLAS kernel
moves it, and the controller's frequency response, by parts in a thousand, while ``gamma_lmi``
stays within its tolerance.  So the synthesized controller of each such design is stored under
``controllers`` (:func:`controller_record`) and the summaries are those of the stored controller
(:func:`with_controller`): the verification is compared as every other design's, and the synthesis
is compared on its own (:func:`synthesis_differences`): to the bit on the same machine, through
``gamma_lmi`` within ``gamma_tol`` on another.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import datetime
import importlib
import json
import math
import subprocess
import sys
from pathlib import Path

from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "metrics.json"
#: data files in designs/ that are not controller designs (arm and sweep files)
NOT_DESIGNS = ("seed_arm.toml", "payload_arm.toml", "sweep_payload.toml")
PLANTS = ("reduced", "linear", "nonlinear")
#: summary keys that measure the machine (wall, solver and compile times), never compared
TIMING_KEYS = frozenset({"solve_time", "solve_time_s", "synthesis_time_s", "sdp_solver_time_s",
                         "sdp_compile_time_s", "wall_s", "wall_time_s", "solver_s", "sdp_wall_s",
                         "sdp_solver_s", "sdp_compile_s", "elapsed_s"})


#: relative tolerance of :func:`differences` on the machine that computed the stored values
RTOL = 1e-12
ATOL = 1e-18        # a quantity that is 0 in one run and rounding noise in the other
#: relative and absolute (SI: rad, m, s, 1) tolerances on a machine whose arithmetic differs
#: (:func:`machine`): the rounding there is amplified through the Riccati equations, the
#: simulations and the step check.  Measured by changing the BLAS kernel alone
#: (``OPENBLAS_CORETYPE=Haswell`` instead of SkylakeX on one processor, the H-infinity designs
#: verified with their stored controllers): every value moved by at most 1.7e-7 of itself, or by at
#: most 1.8e-11 where it is a small difference of large quantities (final errors of 1e-5 rad and
#: below); these tolerances leave a margin of five to fifty over that
CROSS_MACHINE_RTOL = 1e-6
CROSS_MACHINE_ATOL = 1e-9
#: the exact plant's Newton work, whose count follows the rounding wherever an iteration ends near
#: the tolerance: compared to :data:`CROSS_MACHINE_COUNT_RTOL` on another machine (the same change
#: of BLAS kernel moved them by at most 11 of 3555), exactly on the same one
SOLVER_COUNTS = frozenset({"newton_iterations", "factorizations"})
CROSS_MACHINE_COUNT_RTOL = 1e-2
#: controller kinds built from the solution of an SDP (module docstring, "Controllers from an SDP")
SDP_KINDS = ("hinf",)
#: distributions whose versions take part in :func:`machine` besides flexctl's reported ones
_ARITHMETIC_DISTRIBUTIONS = ("numba", "llvmlite", "osqp", "daqp", "qdldl", "scs")
#: modules whose import loads a BLAS library (:func:`machine` lists them all)
_BLAS_MODULES = ("numpy", "scipy.linalg", "cvxpy", "clarabel", "scs", "osqp", "casadi", "control", "slycot")
#: checks whose value and note come from the closed-loop eigen-analysis
EIGEN_CHECKS = ("closed_loop_stable", "min_damping")
#: largest relative change of an eigen-analysis number that ``--eigen`` accepts (rounding)
EIGEN_CHANGE_LIMIT = 1e-10


def design_files() -> list[Path]:
    """Every controller design shipped in ``designs/``, sorted by name."""
    return sorted(p for p in (ROOT / "designs").glob("*.toml") if p.name not in NOT_DESIGNS)


def is_timing(key: str) -> bool:
    """Whether a summary key holds a time measured on the machine rather than a simulated one."""
    return key in TIMING_KEYS or "wall" in key or key.startswith(("solve_time", "synthesis_time", "sdp_"))


def machine() -> dict:
    """What decides the rounding of a run here: the processor (model name, family, model, stepping
    and a digest of its feature flags), the BLAS libraries (API, kernel, version) and the versions
    of the numerical libraries."""
    import hashlib
    from importlib import metadata

    from flexctl._blas import blas_info
    from flexctl._versions import versions

    cpu: dict = {}
    try:
        block = Path("/proc/cpuinfo").read_text(encoding="utf-8").split("\n\n")[0]
    except OSError:
        block = ""
    for line in block.splitlines():
        key, _, value = (part.strip() for part in line.partition(":"))
        if key in ("model name", "cpu family", "model", "stepping"):
            cpu[key] = value
        elif key == "flags":
            cpu["flags_sha256"] = hashlib.sha256(" ".join(sorted(value.split())).encode()).hexdigest()[:16]
    software = {k: v for k, v in versions().items() if k != "flexctl"}
    for d in _ARITHMETIC_DISTRIBUTIONS:
        try:
            software[d] = metadata.version(d)
        except metadata.PackageNotFoundError:
            software[d] = "not installed"
    for module in _BLAS_MODULES:        # the libraries a design's run loads, whatever has run before
        try:
            importlib.import_module(module)
        except ImportError:
            pass
    blas = sorted(({k: b[k] for k in ("internal_api", "architecture", "version")} for b in blas_info()),
                  key=lambda b: json.dumps(b, sort_keys=True))
    return {"cpu": cpu, "blas": blas, "software": software}


def controller_record(controller) -> dict | None:
    """The continuous ``e -> u`` controller of an SDP-built design (:data:`SDP_KINDS`) as plain
    lists, with its ``gamma_lmi`` and the ``gamma_tol`` it was solved to; None for other kinds."""
    from flexctl.verification.robustness import feedback_controller

    if controller.kind not in SDP_KINDS:
        return None
    K = feedback_controller(controller)
    rec = {k: [[float(x) for x in row] for row in getattr(K, k)] for k in ("A", "B", "C", "D")}
    return {**rec, "gamma_lmi": float(controller.info["gamma_lmi"]),
            "gamma_tol": float(controller.settings["gamma_tol"])}


def with_controller(controller, record: dict):
    """``controller`` with its LTI part replaced by the stored ``record`` (:func:`controller_record`):
    the same wrapping (feed-forward prefilter, sample time, measurements)."""
    import dataclasses

    import control
    import numpy as np

    from flexctl.synthesis.hinf import HinfFactory
    from flexctl.verification.robustness import feedback_controller

    old = feedback_controller(controller)
    K = control.ss(*(np.array(record[k], float).reshape(np.shape(getattr(old, k))) for k in ("A", "B", "C", "D")),
                   inputs=old.input_labels, outputs=old.output_labels)
    if controller.factory is None:
        return dataclasses.replace(controller, lti=K)
    return dataclasses.replace(controller, factory=HinfFactory(K, controller.dt, controller.factory.C_ff))


def synthesis_differences(stored: dict, computed: dict, same_machine: bool) -> list[str]:
    """Where a fresh synthesis (:func:`controller_record`) differs from the stored one: every number
    to :data:`RTOL` on the same machine; elsewhere ``gamma_lmi`` within the ``gamma_tol`` it was
    solved to, and the same shape of controller."""
    import numpy as np

    if same_machine:
        return differences(stored, computed)
    out = [f"/{k}: shape {np.shape(computed[k])} != {np.shape(stored[k])}" for k in ("A", "B", "C", "D")
           if np.shape(computed[k]) != np.shape(stored[k])]
    tol = stored["gamma_tol"] * stored["gamma_lmi"]
    if not abs(computed["gamma_lmi"] - stored["gamma_lmi"]) <= tol:
        out.append(f"/gamma_lmi: {computed['gamma_lmi']!r} != {stored['gamma_lmi']!r} (beyond gamma_tol)")
    return out


def run_design(path: Path, plants: tuple[str, ...] = PLANTS, controller: dict | None = None) -> tuple[dict, dict | None]:
    """JSON-ready :meth:`VerificationResult.summary` per plant of the design file ``path``, through
    the project's route (load, reduce, synthesize, :func:`flexctl.pipeline.verify_design`), and the
    synthesized controller's :func:`controller_record`.  With ``controller`` (a stored record) the
    plants are verified with that controller instead of the fresh one."""
    from flexctl._json import to_jsonable
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize, verify_design

    spec = load_design(path)
    reduced = reduce_for(spec, CACHE)
    fresh = synthesize(spec, reduced, CACHE)
    record = controller_record(fresh)
    used = fresh if controller is None else with_controller(fresh, controller)
    results = verify_design(spec, used, plants, reduced=reduced, cache=CACHE)
    # through JSON text, as metrics.json is written: numpy to plain types, non-finite to null
    return json.loads(json.dumps(to_jsonable({p: r.summary() for p, r in results.items()}), default=str)), record


def differences(expected, actual, path: str = "", rtol: float = RTOL, atol: float = ATOL,
                count_rtol: float = 0.0) -> list[str]:
    """Where ``actual`` differs from ``expected`` (a JSON tree), timing keys left out: numbers to
    ``rtol`` relative or ``atol`` absolute (default :data:`RTOL`, :data:`ATOL`), the
    :data:`SOLVER_COUNTS` to ``count_rtol`` relative (default exactly), other whole numbers,
    strings, booleans and nulls exactly."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return [f"{path}: {actual!r} is not a mapping"]
        keys = [k for k in {*expected, *actual} if not is_timing(k)]
        out = []
        for k in sorted(keys):
            if k not in actual or k not in expected:
                out.append(f"{path}/{k}: only in {'stored' if k in expected else 'computed'}")
            else:
                out += differences(expected[k], actual[k], f"{path}/{k}", rtol, atol, count_rtol)
        return out
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{path}: {actual!r} != {expected!r}"]
        return [d for i, (e, a) in enumerate(zip(expected, actual)) for d in differences(e, a, f"{path}[{i}]", rtol, atol, count_rtol)]
    if isinstance(expected, float) and isinstance(actual, (int, float)) and not isinstance(actual, bool):
        ok = math.isclose(actual, expected, rel_tol=rtol, abs_tol=atol)
        return [] if ok else [f"{path}: {actual!r} != {expected!r}"]
    if (count_rtol and type(expected) is int and type(actual) is int
            and path.rsplit("/", 1)[-1] in SOLVER_COUNTS):
        return [] if abs(actual - expected) <= count_rtol * abs(expected) else [f"{path}: {actual!r} != {expected!r}"]
    if type(actual) is not type(expected) or actual != expected:
        return [f"{path}: {actual!r} != {expected!r}"]
    return []


def eigen_fields(summary: dict) -> tuple[dict, dict]:
    """One plant's summary split into (its eigen-analysis fields, the rest): ``metrics.closed_loop``
    and the :data:`EIGEN_CHECKS` checks (by name) against every other key and check."""
    metrics = dict(summary["metrics"])
    eig = {"metrics": {"closed_loop": metrics.pop("closed_loop", None)},
           "checks": {c["name"]: c for c in summary["checks"] if c["name"] in EIGEN_CHECKS}}
    rest = {**summary, "metrics": metrics, "checks": [c for c in summary["checks"] if c["name"] not in EIGEN_CHECKS]}
    return eig, rest


def _largest_change(expected, actual, path: str = "") -> tuple[float, str, list[str]]:
    """Largest relative change of the numbers of two JSON trees of the same shape, where, and every
    place where the shape, a string, a boolean or a whole number differs."""
    if isinstance(expected, dict) or isinstance(expected, list):
        same = (isinstance(actual, dict) and set(actual) == set(expected)) if isinstance(expected, dict) \
            else (isinstance(actual, list) and len(actual) == len(expected))
        if not same:
            return 0.0, path, [f"{path}: {actual!r} != {expected!r}"]
        items = [(k, expected[k], actual[k]) for k in sorted(expected)] if isinstance(expected, dict) \
            else [(i, e, a) for i, (e, a) in enumerate(zip(expected, actual))]
        best, where, bad = 0.0, path, []
        for k, e, a in items:
            r, w, b = _largest_change(e, a, f"{path}/{k}" if isinstance(expected, dict) else f"{path}[{k}]")
            bad += b
            if r > best:
                best, where = r, w
        return best, where, bad
    if isinstance(expected, float) and isinstance(actual, float):
        scale = max(abs(expected), abs(actual))
        return (abs(actual - expected) / scale if scale > 0 else 0.0), path, []
    if type(actual) is not type(expected) or actual != expected:
        return 0.0, path, [f"{path}: {actual!r} != {expected!r}"]
    return 0.0, path, []


def refresh_eigen(stored: dict, computed: dict) -> tuple[dict, float, str, list[str]]:
    """``stored["designs"]`` with the eigen-analysis fields of ``computed`` (designs -> plants ->
    summary), the largest relative change among them and where, and every reason to refuse."""
    designs, best, where, bad = {}, 0.0, "", []
    for name, plants in stored["designs"].items():
        designs[name] = {}
        for plant, old in plants.items():
            new = computed[name][plant]
            (e_old, r_old), (e_new, r_new) = eigen_fields(old), eigen_fields(new)
            bad += differences(r_old, r_new, f"{name}/{plant}")
            r, w, b = _largest_change(e_old, e_new, f"{name}/{plant}")
            bad += b
            if r > best:
                best, where = r, w
            merged = dict(old)
            merged["metrics"] = {k: (new["metrics"][k] if k == "closed_loop" else v) for k, v in old["metrics"].items()}
            merged["checks"] = [e_new["checks"].get(c["name"], c) if c["name"] in EIGEN_CHECKS else c
                                for c in old["checks"]]
            designs[name][plant] = merged
    if best > EIGEN_CHANGE_LIMIT:
        bad.append(f"{where}: relative change {best:.3g} above {EIGEN_CHANGE_LIMIT:g}")
    return designs, best, where, bad


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def _refresh_design(stored: dict, name: str, reason: str) -> int:
    """Recompute the entry of design ``name`` alone (its results change on purpose), add the entry of a
    new shipped design, or drop the entry of a design no longer shipped; provenance recorded."""
    import hashlib

    path = ROOT / "designs" / name
    shipped = path in design_files()
    if name not in stored["designs"] and not shipped:
        print(f"make_golden.py: --design {name!r}: neither a shipped design nor one in the golden file",
              file=sys.stderr)
        return 2
    if _git("status", "--porcelain", "--untracked-files=no", "--", "flexctl", "designs"):
        print("not written: flexctl/ or designs/ has uncommitted changes: commit what is kept",
              file=sys.stderr)
        return 1
    if shipped and _git("status", "--porcelain", "--", str(path)):
        print(f"not written: {name} is not committed", file=sys.stderr)
        return 1
    entry = {"design": name}
    machines, controllers = dict(stored.get("machines", {})), dict(stored.get("controllers", {}))
    machines.pop(name, None)
    controllers.pop(name, None)
    if shipped:
        print(f"{name} ...", flush=True)
        stored["designs"][name], record = run_design(path, tuple(stored["designs"].get(name, PLANTS)))
        stored["designs"] = dict(sorted(stored["designs"].items()))
        machines[name] = machine()
        if record is not None:
            controllers[name] = record
        entry["design_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    else:
        del stored["designs"][name]
        entry["removed"] = True
    stored["machines"], stored["controllers"] = dict(sorted(machines.items())), dict(sorted(controllers.items()))
    prov = dict(stored["provenance"])
    prov["recomputed"] = [*prov.get("recomputed", []), {
        **entry,
        "commit": _git("rev-parse", "HEAD"),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "reason": reason, "command": 'python3 tests/golden/make_golden.py --design NAME "reason"'}]
    _write({**stored, "provenance": prov})
    print(f"wrote {GOLDEN.relative_to(ROOT)}: {name}{'' if shipped else ' removed'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    sys.path.insert(0, str(ROOT))
    import flexctl

    if argv and not ((argv[0] == "--eigen" and len(argv) == 2) or (argv[0] == "--design" and len(argv) == 3)):
        print('usage: make_golden.py [--eigen "reason" | --design NAME "reason"]', file=sys.stderr)
        return 2
    stored = json.loads(GOLDEN.read_text(encoding="utf-8")) if argv else None
    if argv and argv[0] == "--design":
        return _refresh_design(stored, argv[1], argv[2])
    designs, controllers = {}, {}
    for path in design_files():
        print(f"{path.name} ...", flush=True)
        if stored:      # --eigen: the stored controllers, so that only the eigen-analysis moves
            designs[path.name], _ = run_design(path, tuple(stored["designs"][path.name]),
                                               stored.get("controllers", {}).get(path.name))
        else:
            designs[path.name], record = run_design(path)
            if record is not None:
                controllers[path.name] = record
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no", "--", "flexctl"))
    date = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    if stored is not None:
        merged, best, where, bad = refresh_eigen(stored, designs)
        if dirty:
            bad.append("flexctl/ has uncommitted changes: commit the code whose results are kept")
        if bad:
            print(f"not written: {len(bad)} reasons\n" + "\n".join(bad[:40]), file=sys.stderr)
            return 1
        prov = dict(stored["provenance"])
        prov["recomputed"] = [*prov.get("recomputed", []), {
            "fields": ["metrics.closed_loop", *(f"checks[{c}]" for c in EIGEN_CHECKS)],
            "commit": _git("rev-parse", "HEAD"), "date": date, "reason": argv[1],
            "largest_relative_change": best, "largest_change_at": where,
            "command": 'python3 tests/golden/make_golden.py --eigen "reason"'}]
        _write({**stored, "provenance": prov, "designs": merged})
        print(f"wrote {GOLDEN.relative_to(ROOT)}: eigen-analysis fields, largest change {best:.3g} at {where}")
        return 0
    doc = {"provenance": {"commit": _git("rev-parse", "HEAD"), "flexctl_modified": dirty,
                          "date": date,
                          "flexctl_version": flexctl.__version__, "python": sys.version.split()[0],
                          "command": "python3 tests/golden/make_golden.py", "plants": list(PLANTS),
                          "timing_keys_ignored": sorted(TIMING_KEYS)},
           "machines": {name: machine() for name in designs}, "controllers": controllers, "designs": designs}
    _write(doc)
    print(f"wrote {GOLDEN.relative_to(ROOT)}")
    return 0


def _write(doc: dict) -> None:
    """``tests/golden/metrics.json``: provenance, the machine per design, the stored SDP controllers
    and the summaries, in that order."""
    keys = ("provenance", "machines", "controllers", "designs")
    GOLDEN.write_text(json.dumps({k: doc.get(k, {}) for k in keys}, indent=1, allow_nan=False) + "\n",
                      encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
