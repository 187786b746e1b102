"""JSON and MATLAB ``.mat`` export bundles of a design (layout in ``docs/export.md``).

Top-level entries (a MATLAB variable each, a key of the JSON object each):

* ``controller``: the discrete controller ``e -> u`` at the sample time (an MPC's
  unconstrained linear equivalent, ``form = 'mpc_linear_equivalent'``), torque limits;
* ``prefilter`` (H-infinity with the feed-forward prefilter): ``C_ff``;
* ``mpc`` (MPC): prediction model, weights, Kalman gain, terminal cost, QP data;
* ``design_model_c``, ``design_model_d``: the reduced design model, continuous and ZOH at ``Ts``;
* ``plant_c``, ``plant_d``: the full linear plant, continuous and ZOH at ``Ts``;
* ``maneuver``: time, rigid reference, feed-forward torque table, reference of the measured outputs;
* ``provenance``: design and arm file SHA-256, versions.

JSON numbers are exact (shortest round-trip text); the only non-finite numbers, the infinite
bounds of an MPC's QP data (``qp_lba0`` lower, ``qp_uba0`` upper), are null.
"""
from __future__ import annotations

import io
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import control
import numpy as np

from ..pipeline import ModelCache
from ..synthesis.controller import Controller
from ._systems import controller_records, maneuver_record, plant_records, provenance

if TYPE_CHECKING:
    from ..spec import DesignSpec

__all__ = ["build_bundle", "bundle_json", "bundle_mat", "systems_from_json", "systems_from_mat", "SYSTEMS",
           "FORMAT_VERSION"]

#: the entries of a bundle that are linear systems
SYSTEMS = ("controller", "design_model_c", "design_model_d", "plant_c", "plant_d")

#: layout version written to ``provenance.format_version``
FORMAT_VERSION = 1


def build_bundle(spec: DesignSpec, controller: Controller, cache: ModelCache | None = None) -> dict[str, Any]:
    """Every entry of the bundle (module docstring) as arrays, strings and numbers (``cache``: where
    the arm's modal model is kept)."""
    out = {**controller_records(spec, controller), **plant_records(spec, controller, cache),
           "maneuver": maneuver_record(spec, controller)}
    out["provenance"] = {**provenance(spec), "format_version": FORMAT_VERSION}
    return out


def bundle_json(bundle: Mapping[str, Any]) -> str:
    """The bundle as JSON text (infinite QP bounds as null)."""
    from .._json import to_jsonable

    return json.dumps(to_jsonable(bundle), indent=1, allow_nan=False) + "\n"


def _to_mat(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _to_mat(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)) and all(isinstance(v, str) for v in obj):
        cell = np.empty((len(obj), 1), dtype=object)      # a MATLAB cell array of char (column)
        for i, v in enumerate(obj):
            cell[i, 0] = v
        return cell
    if isinstance(obj, (bool, np.bool_)):
        return np.float64(obj)
    return obj


def bundle_mat(bundle: Mapping[str, Any]) -> bytes:
    """The bundle as a MATLAB 5 ``.mat`` file (compressed), one variable per entry."""
    from scipy.io import savemat

    buf = io.BytesIO()
    savemat(buf, _to_mat(bundle), long_field_names=True, do_compression=True, oned_as="column")
    data = bytearray(buf.getvalue())
    # the 116-byte descriptive text of the header carries a creation time: a fixed text instead, so
    # that the same design gives the same file
    data[:116] = b"MATLAB 5.0 MAT-file, written by flexctl (scipy.io.savemat)".ljust(116)
    return bytes(data)


def _matrix(v: Any) -> np.ndarray:
    return np.array(v, float) if len(v) else np.zeros((0, 0))


def _statespace(rec: Mapping[str, Any], A, B, C, D) -> control.StateSpace:
    return control.ss(A, B, C, D, float(rec["Ts"]), inputs=list(rec["InputName"]),
                      outputs=list(rec["OutputName"]), states=list(rec["StateName"]))


def systems_from_json(source: str | Path) -> dict[str, control.StateSpace]:
    """The linear systems of a JSON bundle (a path or the JSON text) as ``control.StateSpace``."""
    text = Path(source).read_text(encoding="utf-8") if isinstance(source, Path) or not str(source).lstrip() \
        .startswith("{") else str(source)
    data = json.loads(text)
    return {k: _statespace(data[k], *(_matrix(data[k][m]) for m in "ABCD")) for k in SYSTEMS if k in data}


def systems_from_mat(path: str | Path) -> dict[str, control.StateSpace]:
    """The linear systems of a ``.mat`` bundle (``scipy.io.loadmat``) as ``control.StateSpace``."""
    from scipy.io import loadmat

    m = loadmat(str(path), squeeze_me=False, struct_as_record=True)
    out = {}
    for k in SYSTEMS:
        if k not in m:
            continue
        s = m[k][0, 0]
        rec = {"Ts": float(s["Ts"].ravel()[0]),
               **{f: [str(c[0]) if c.size else "" for c in s[f].ravel()] for f in ("InputName", "OutputName",
                                                                                   "StateName")}}
        out[k] = _statespace(rec, *(np.asarray(s[n], float) for n in "ABCD"))
    return out
