"""``flexctl design``: synthesis only; prints the controller summary."""
from __future__ import annotations

import argparse

from ._common import add_design_argument, dump_json


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_design_argument(p, default=None, takes="any")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--check", action="store_true",
                   help="validate the file only (a controller design, an arm file or a sweep file): exit 0 "
                        "when valid, 2 with one line naming the key otherwise; nothing is synthesized or simulated")


def controller_summary(spec, controller) -> dict:
    """Summary: type, order, sample time, gains, poles on the design model, timing.

    Complex values (the poles) stay complex arrays; :func:`~flexctl._json.dump_json` writes each
    complex number as ``[real, imag]``.
    """
    import numpy as np

    info = dict(controller.info)
    poles = np.asarray(info.get("closed_loop_poles", []), complex)
    out = {
        "design": spec.file, "name": spec.name, "controller": controller.kind, "order": controller.order,
        "sample_time_s": controller.dt, "measurements": list(controller.measurements),
        "design_model_states": int(controller.design_model.nstates),
        "closed_loop_poles_domain": info.get("pole_domain", ""),
        "closed_loop_poles": poles,
        "synthesis_time_s": info.get("synthesis_time_s"),
    }
    for k, v in info.items():
        if k not in ("closed_loop_poles", "pole_domain", "synthesis_time_s"):
            out[k] = v
    return out


def pole_rows(poles, dt: float | None) -> list[str]:
    """One text row per pole (one per conjugate pair), slowest first: the pole as ``s`` (1/s), its
    natural frequency (Hz) and damping, and for a discrete pole ``|z|``.

    A discrete pole is shown by its continuous equivalent on the principal branch
    (:func:`flexctl.report.figures.continuous_equivalent`, as the report's pole table).  A pole
    at ``z = 0`` (deadbeat: the mode is gone after one sample) has none and is shown as such,
    after the others.
    """
    import numpy as np

    from ..report.figures import continuous_equivalent

    z = np.asarray(poles, complex)
    deadbeat = (z == 0) if dt is not None else np.zeros(z.shape, bool)
    sc = continuous_equivalent(z, dt)
    rows = []
    for i in np.flatnonzero(~deadbeat)[np.argsort(np.abs(sc[~deadbeat]), kind="stable")]:
        if sc[i].imag < 0:
            continue
        mag = abs(sc[i])
        zeta = -sc[i].real / mag if mag > 0 else 1.0
        row = f"{sc[i].real:12.4f} {sc[i].imag:+12.4f}j   {mag / (2 * np.pi):9.3f} Hz   zeta {zeta:.4f}"
        rows.append(row + (f"   |z| {abs(z[i]):.6f}" if dt is not None else ""))
    rows += ["z = 0 (deadbeat: no continuous equivalent, no frequency)"] * int(deadbeat.sum())
    return rows


def _print_text(s: dict) -> None:
    print(f"{s['name']} ({s['design']}): {s['controller']} controller, order {s['order']}, "
          f"sample time {s['sample_time_s'] * 1e3:.3g} ms, measurements {', '.join(s['measurements'])}")
    print(f"  design model: {s['design_model_states']} states; synthesis {s['synthesis_time_s']:.3f} s")
    for k in ("K_norm", "L_norm", "gamma", "riccati_residual"):
        if k in s and s[k] is not None:
            print(f"  {k}: {float(s[k]):.6g}")
    poles = s["closed_loop_poles"]
    if len(poles):
        discrete = s["closed_loop_poles_domain"].startswith("z")
        print(f"  closed-loop poles on the design model ({s['closed_loop_poles_domain']}), "
              "as s (1/s), f (Hz), damping" + (", |z|:" if discrete else ":"))
        for row in pole_rows(poles, s["sample_time_s"] if discrete else None):
            print(f"    {row}")


def check_file(path: str) -> str:
    """Validate any design file by its kind; one line describing it (DesignError otherwise)."""
    from .._validate import FILE_KINDS, file_kind, load_toml

    kind = file_kind(load_toml(path))
    if kind == "design":
        from ..design import load_design
        from ..pipeline import check_design

        spec = load_design(path)
        check_design(spec)
        text = f"controller {spec.controller!r}, arm file {spec.plant_file}"
    elif kind == "sweep":
        from ..sweep import load_sweep

        sw = load_sweep(path)
        text = f"{sw.samples} samples per grid point of {', '.join(map(str, sw.designs))}"
    else:
        from ..params import load_arm

        arm = load_arm(path)
        text = f"{arm.name!r}, {arm.elements_per_link} elements per link"
    return f"{path}: valid: {FILE_KINDS[kind or 'arm'][0]} ({text})"


def run(args: argparse.Namespace) -> int:
    if args.check:
        print(check_file(args.design))
        return 0
    from ..design import load_design
    from ..pipeline import synthesize

    spec = load_design(args.design)
    controller = synthesize(spec)
    s = controller_summary(spec, controller)
    if args.json:
        print(dump_json(s))
    else:
        _print_text(s)
    return 0
