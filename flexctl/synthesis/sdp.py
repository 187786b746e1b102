"""SDP plumbing of the LMI syntheses: solving a cvxpy problem reproducibly, and logging the solves.

Clarabel runs single-threaded (multithreaded factorizations are not bit-reproducible) with
its faer KKT solver (supernodal LDL, much faster on dense PSD-cone blocks) when the installed
Clarabel has it; a numerical failure is retried with looser feasibility tolerances.
"""
from __future__ import annotations

import time
from typing import Any

import cvxpy as cp

from ..settings import SDP_SOLVERS as SOLVERS

__all__ = ["SOLVERS", "FEAS_TOL", "OK", "solve_sdp", "SDPLog", "sym", "clarabel_kkt_method"]

FEAS_TOL = 1e-8            # solver primal/dual feasibility tolerance (Clarabel tol_feas)
OK = ("optimal",)          # the statuses accepted as solved
_CLARABEL_THREADS = 1      # single-threaded: bit-reproducible factorizations


def clarabel_kkt_method() -> str:
    """``"faer"`` (supernodal LDL, much faster on the dense PSD-cone blocks) when this Clarabel has it."""
    global _KKT_METHOD
    if _KKT_METHOD is None:
        x = cp.Variable()
        try:
            cp.Problem(cp.Minimize(x), [x >= 1]).solve(solver="CLARABEL", direct_solve_method="faer",
                                                      max_threads=1)
            _KKT_METHOD = "faer"
        except Exception:  # noqa: BLE001 -- older Clarabel: "Bad settings" raised as a bare Exception
            _KKT_METHOD = "qdldl"
    return _KKT_METHOD


_KKT_METHOD: str | None = None


def solve_sdp(prob: cp.Problem, solver: str, tol: float) -> tuple[str, float, dict[str, Any]]:
    """Solve; on a numerical failure retry with looser feasibility tolerances (1e-7, then 1e-6).

    Clarabel runs single-threaded (multithreaded factorizations are not
    bit-reproducible) with the faer KKT solver when available.

    Returns the status (``"optimal"`` etc. or ``"solver_error (...)"``), the wall
    time (s) and ``{"solver_s", "iterations", "solves"}`` summed over the retries.
    """
    t0 = time.perf_counter()
    if solver == "CLARABEL":
        base = {"max_iter": 400, "max_threads": _CLARABEL_THREADS, "direct_solve_method": clarabel_kkt_method()}
        ladder = [{**base, "tol_gap_rel": tol, "tol_gap_abs": tol * 1e-3, "tol_feas": FEAS_TOL},
                  {**base, "tol_gap_rel": max(tol, 1e-3), "tol_gap_abs": 1e-7, "tol_feas": 1e-7},
                  {**base, "tol_gap_rel": max(tol, 1e-3), "tol_gap_abs": 1e-6, "tol_feas": 1e-6}]
    else:
        ladder = [{"eps": min(tol, 1e-6), "max_iters": 100000}]
    status, info = "", {"solver_s": 0.0, "iterations": 0, "solves": 0}
    for opts in ladder:
        info["solves"] += 1
        try:
            prob.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            status = f"solver_error ({exc})"
            continue
        finally:
            st = prob.solver_stats
            if st is not None:
                info["solver_s"] += float(st.solve_time or 0.0)
                info["iterations"] += int(st.num_iters or 0)
        status = str(prob.status)
        if status in OK:
            break
    return status, time.perf_counter() - t0, info


def sym(M: cp.Expression) -> cp.Expression:
    """``(M + M') / 2``: a block matrix built from symmetric pieces, symmetric to cvxpy too."""
    return 0.5 * (M + M.T)


class SDPLog:
    """Per-SDP wall, solver and compile (wall - solver) times, and solver iterations.

    :meth:`solve` solves one problem by :func:`solve_sdp` and records it under a label;
    :meth:`summary` gives the rows and their sums.
    """

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def solve(self, prob: cp.Problem, solver: str, tol: float, what: str) -> str:
        status, dt, info = solve_sdp(prob, solver, tol)
        self.rows.append({"sdp": what, "status": status, "wall_s": dt, **info})
        return status

    @property
    def n_sdp(self) -> int:
        return len(self.rows)

    def summary(self) -> dict[str, Any]:
        wall = sum(r["wall_s"] for r in self.rows)
        solver = sum(r["solver_s"] for r in self.rows)
        return {"sdp": self.rows, "sdp_wall_s": wall, "sdp_solver_s": solver,
                "sdp_compile_s": wall - solver}
