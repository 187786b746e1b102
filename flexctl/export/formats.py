"""The export formats and the QP solvers an MPC's generated C can stand for (light: no numerics)."""
from __future__ import annotations

__all__ = ["FORMATS", "CODEGEN_SOLVER", "CODEGEN_FORMULATION", "EXACT_QP_SOLVERS"]

#: export formats of ``flexctl export``
FORMATS = ("json", "mat", "c")

#: the ``casadi.conic`` plugin whose generated C is the MPC module's QP solve: CasADi's wrapper of
#: the daqp library (the generated code calls it; the module is linked against daqp)
CODEGEN_SOLVER = "daqp"

#: the QP formulation :data:`CODEGEN_SOLVER` takes (daqp needs a positive definite Hessian)
CODEGEN_FORMULATION = "condensed"

#: QP solvers that return the QP's exact optimum (active set, to rounding): a design verified
#: with one of them is the same controller as its :data:`CODEGEN_SOLVER` solve
EXACT_QP_SOLVERS = ("daqp", "qpoases", "qrqp")
