"""``<p>_controller_check.c``: a self-contained C program that replays the design's maneuver through the
generated controller and compares its torques with the Python controller's.

The test vectors are the Python closed loop on the full linear plant
(:func:`flexctl.export.inloop.python_loop`): per sample the controller's inputs (measured outputs
with the seeded noise, references, feed-forward) and the applied torque.  Built on the target with
the controller's sources (an MPC's with the daqp library), the program prints the largest torque
difference and exits 0 when it is within the tolerance (1e-12 N m for LTI controllers, 1e-7 N m for
an MPC: solver tolerances), 1 otherwise: the check an embedded engineer runs after porting the
module to a new compiler, CPU or daqp build.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from ..pipeline import ModelCache
from ..synthesis.controller import Controller
from ._ctext import banner, c_array, c_number

if TYPE_CHECKING:
    from ..spec import DesignSpec

__all__ = ["check_source", "TOLERANCE"]

#: torque tolerance (N m) of the replay: LTI controllers, MPC
TOLERANCE = {"lti": 1e-12, "mpc": 1e-7}


def check_source(spec: DesignSpec, controller: Controller, prefix: str, provenance: dict,
                 cache: ModelCache | None = None) -> str:
    """The text of ``<prefix>_controller_check.c`` (``controller``: the one the C was generated from;
    ``cache``: where the arm's modal model is kept)."""
    from .inloop import loop_setup, python_loop

    setup = loop_setup(spec, controller, cache)
    rec = python_loop(setup, controller)
    n = rec.tau.shape[0]
    mi = setup.measured
    y = rec.y[:, mi] + setup.noise[:n]
    r = setup.r_all[:n, mi]
    ff = setup.ref.tau_ff
    tol = TOLERANCE["mpc" if controller.kind == "mpc" else "lti"]
    P = prefix.upper()
    what = (f"Replay check of {prefix}_controller: {n} samples of the design's maneuver on the full linear "
            f"plant, torques within {tol:g} N m of the Python controller")
    if controller.kind == "mpc":
        from .c_mpc import DEPENDS

        head = banner(spec, provenance, what, DEPENDS.format(p=prefix))
    else:
        head = banner(spec, provenance, what)
    return f"""{head}#include <math.h>
#include <stdio.h>
#include "{prefix}_controller.h"

#define NS {n}
#define NFF {ff.shape[0]}
#define TOL {c_number(tol)}

{c_array("Y", y, f"controller input y per sample ({n} x {y.shape[1]})")}
{c_array("R", r, f"reference per sample ({n} x {r.shape[1]})")}
{c_array("FF", ff, f"feed-forward torque table ({ff.shape[0]} x 2) [N m]")}
{c_array("TAU", rec.tau, f"applied torque of the Python controller ({n} x 2) [N m]")}
int main(void) {{
  static {prefix}_state s;
  double ff[{P}_FF_ROWS * {P}_NU], tau[{P}_NU], worst = 0.0;
  long k, worst_k = 0;
  int i, j;
  {prefix}_init(&s);
  {prefix}_reset(&s);
  for (k = 0; k < NS; ++k) {{
    for (i = 0; i < {P}_FF_ROWS; ++i) {{   /* rows k, k+1, ...; the last row past the end */
      long row = k + i < NFF ? k + i : NFF - 1;
      for (j = 0; j < {P}_NU; ++j) ff[i * {P}_NU + j] = FF[row * {P}_NU + j];
    }}
    {prefix}_step(&s, Y + k * {P}_NY, R + k * {P}_NY, ff, tau);
    for (j = 0; j < {P}_NU; ++j) {{
      double d = fabs(tau[j] - TAU[k * {P}_NU + j]);
      if (!(d <= worst)) {{
        worst = d;
        worst_k = k;
      }}
    }}
  }}
  printf("{prefix}: %d samples, max |tau - tau_python| = %.3g N m at sample %ld (tolerance %.3g): %s\\n",
         NS, worst, worst_k, TOL, worst <= TOL ? "OK" : "FAIL");
  return worst <= TOL ? 0 : 1;
}}
"""
