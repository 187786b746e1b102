"""C99 module of an LTI controller (LQG, H-infinity with its feed-forward prefilter).

Per sample, ``<p>_step`` computes what :class:`flexctl.synthesis.controller.LTIRuntime`
(and :class:`flexctl.synthesis.hinf.HinfRuntime`) compute, in the same order::

    e   = (r + C_ff tau_ff) - y          (C_ff = 0 without prefilter)
    u   = Ck x + Dk e                   torque correction (N m)
    x   = Ak x + Bk e
    tau = clamp(tau_ff + u, -limit, limit)

and returns a bit mask of the saturated joints (bit j: joint j + 1).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..synthesis.controller import Controller
from ._ctext import SATURATE, api_declarations, banner, c_array, c_identifier, c_number, common_definitions
from ._systems import controller_form, unit_of

if TYPE_CHECKING:
    from ..spec import DesignSpec

__all__ = ["lti_sources"]

STEP_DOC = """ *   y[{P}_NY]      measured outputs (deviation coordinates of the linear plant, SI)
 *   r[{P}_NY]      their references
 *   tau_ff[{P}_NU] rigid-body feed-forward torque held over this sample [N m]
 *   tau[{P}_NU]    out: applied torque, tau_ff + u saturated at +-{p}_torque_limit [N m]
 * Returns the saturated joints as a bit mask (bit j: joint j + 1)."""


def _signals(meas) -> str:
    return ", ".join(f"{m} [{unit_of(m)}]" for m in meas)


def lti_sources(spec: DesignSpec, controller: Controller, provenance: dict) -> dict[str, str]:
    """``{file name: text}`` of ``<p>_controller.h`` and ``<p>_controller.c`` (``p`` the design name
    as a C identifier)."""
    Kd, form, C_ff = controller_form(controller)
    if form == "mpc_linear_equivalent":
        raise TypeError("an MPC is exported by flexctl.export.c_mpc")
    p = c_identifier(spec.name)
    P = p.upper()
    A, B, C, D = (np.asarray(m, float) for m in (Kd.A, Kd.B, Kd.C, Kd.D))
    nx, ny, nu = A.shape[0], B.shape[1], C.shape[0]
    meas = list(controller.measurements)
    lim = np.asarray(spec.torque_limit, float)
    what = (f"{controller.kind} controller of design '{spec.name}': discrete LTI, {nx} states, "
            f"sample time {controller.dt} s" + (", quasi-static feed-forward prefilter" if C_ff is not None else ""))
    head = banner(spec, provenance, what)
    h = f"""{head}#ifndef {P}_CONTROLLER_H
#define {P}_CONTROLLER_H

#define {P}_NX {nx}          /* controller states */
#define {P}_NY {ny}          /* measured outputs: {_signals(meas)} */
#define {P}_NU {nu}          /* torques tau1, tau2 [N m] */
#define {P}_FF_ROWS 1        /* rows of tau_ff read by {p}_step (this sample's feed-forward) */
#define {P}_TS {c_number(controller.dt)}     /* sample time [s] */

/* Everything the controller remembers between samples (fixed size, no allocation). */
typedef struct {{
  double x[{P}_NX];   /* controller state */
  double u[{P}_NU];   /* torque correction of the last step [N m] */
}} {p}_state;

{api_declarations(p, "zero state and correction", STEP_DOC.format(p=p, P=P))}"""
    data = [c_array("K_A", A, f"A ({nx} x {nx}), row-major"), c_array("K_B", B, f"B ({nx} x {ny})"),
            c_array("K_C", C, f"C ({nu} x {nx})"), c_array("K_D", D, f"D ({nu} x {ny})")]
    ref_line = "    double ri = r[i];\n"
    if C_ff is not None:
        data.append(c_array("K_CFF", C_ff, f"prefilter C_ff ({ny} x {nu}): e = r + C_ff tau_ff - y"))
        ref_line = ("    double ff = 0.0;\n"
                    f"    for (j = 0; j < {P}_NU; ++j) ff += K_CFF[i * {P}_NU + j] * tau_ff[j];\n"
                    "    double ri = r[i] + ff;\n")
    c = f"""{head}#include "{p}_controller.h"

{''.join(data)}
{common_definitions(p, lim)}
void {p}_reset({p}_state *s) {{
  int i;
  for (i = 0; i < {P}_NX; ++i) s->x[i] = 0.0;
  for (i = 0; i < {P}_NU; ++i) s->u[i] = 0.0;
}}

int {p}_step({p}_state *s, const double y[], const double r[], const double tau_ff[], double tau[]) {{
  double e[{P}_NY], xn[{P}_NX];
  int i, j, flags = 0;
  for (i = 0; i < {P}_NY; ++i) {{
{ref_line}    e[i] = ri - y[i];
  }}
  for (i = 0; i < {P}_NU; ++i) {{
    double cx = 0.0, de = 0.0;
    for (j = 0; j < {P}_NX; ++j) cx += K_C[i * {P}_NX + j] * s->x[j];
    for (j = 0; j < {P}_NY; ++j) de += K_D[i * {P}_NY + j] * e[j];
    s->u[i] = cx + de;
  }}
  for (i = 0; i < {P}_NX; ++i) {{
    double ax = 0.0, be = 0.0;
    for (j = 0; j < {P}_NX; ++j) ax += K_A[i * {P}_NX + j] * s->x[j];
    for (j = 0; j < {P}_NY; ++j) be += K_B[i * {P}_NY + j] * e[j];
    xn[i] = ax + be;
  }}
  for (i = 0; i < {P}_NX; ++i) s->x[i] = xn[i];
{SATURATE.format(p=p, P=P, u="s->u")}  return flags;
}}
"""
    return {f"{p}_controller.h": h, f"{p}_controller.c": c}
