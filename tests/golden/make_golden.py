"""Regenerate ``tests/golden/metrics.json``: the verification summaries of every shipped
controller design on the reduced, full linear and full nonlinear plants.

Run from the repository root, with the code whose results are to be kept::

    python3 tests/golden/make_golden.py

``tests/test_golden.py`` recomputes the same summaries with :func:`summaries` and compares
them with the stored ones (relative 1e-12, strings and booleans exactly), leaving out the
keys that time the machine (:func:`is_timing`).  The file records the commit, the date, the
flexctl version and this command.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import datetime
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "metrics.json"
#: data files in designs/ that are not controller designs (arm and sweep files)
NOT_DESIGNS = ("seed_arm.toml", "payload_arm.toml", "sweep_payload.toml")
PLANTS = ("reduced", "linear", "nonlinear")
#: summary keys that measure the machine (wall, solver and compile times), never compared
TIMING_KEYS = frozenset({"solve_time", "solve_time_s", "synthesis_time_s", "sdp_solver_time_s",
                         "sdp_compile_time_s", "wall_s", "wall_time_s", "solver_s", "sdp_wall_s",
                         "sdp_solver_s", "sdp_compile_s", "elapsed_s"})


def design_files() -> list[Path]:
    """Every controller design shipped in ``designs/``, sorted by name."""
    return sorted(p for p in (ROOT / "designs").glob("*.toml") if p.name not in NOT_DESIGNS)


def is_timing(key: str) -> bool:
    """Whether a summary key holds a time measured on the machine rather than a simulated one."""
    return key in TIMING_KEYS or "wall" in key or key.startswith(("solve_time", "synthesis_time", "sdp_"))


def summaries(path: Path, plants: tuple[str, ...] = PLANTS) -> dict:
    """JSON-ready :meth:`VerificationResult.summary` per plant of the design file ``path``,
    through the project's route: load, reduce, synthesize, :func:`flexctl.verification.verify_all`."""
    from flexctl._json import to_jsonable
    from flexctl.design import load_design
    from flexctl.pipeline import reduce_for, synthesize, verify_design

    spec = load_design(path)
    reduced = reduce_for(spec)
    controller = synthesize(spec, reduced)
    results = verify_design(spec, controller, plants, reduced=reduced)
    # through JSON text, as metrics.json is written: numpy to plain types, non-finite to null
    return json.loads(json.dumps(to_jsonable({p: r.summary() for p, r in results.items()}), default=str))


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import flexctl

    designs = {}
    for path in design_files():
        print(f"{path.name} ...", flush=True)
        designs[path.name] = summaries(path)
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no", "--", "flexctl"))
    doc = {"provenance": {"commit": _git("rev-parse", "HEAD"), "flexctl_modified": dirty,
                          "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                          "flexctl_version": flexctl.__version__, "python": sys.version.split()[0],
                          "command": "python3 tests/golden/make_golden.py", "plants": list(PLANTS),
                          "timing_keys_ignored": sorted(TIMING_KEYS)},
           "designs": designs}
    GOLDEN.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    print(f"wrote {GOLDEN.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
