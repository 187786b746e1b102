"""``reduce_model``: one entry point, ``method=`` dispatch to the reducers."""
from __future__ import annotations

from typing import Sequence

import control
import numpy as np
import scipy.linalg as la

from .._validate import count_argument, int_in_range
from ..exceptions import DesignError, FlexctlNumericalError
from ..plant.modal import DEFAULT_OUTPUTS, ModalModel, modal_state_matrices
from ._errors import error_system, flexible_norms, measure_errors
from ._modal_form import INPUT_NAMES, ModalForm, block_diag_system, modal_form
from ._result import ErrorMeasures, Projection, ReductionResult, StaticCorrection
from .balanced import balance_flexible
from .modal_truncation import RANKINGS, modal_dc_gain, rank_modes

__all__ = ["reduce_model", "METHODS"]

METHODS = ("modal", "balanced", "balanced-band")


def _check_band(band_hz: Sequence[float]) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in band_hz)
    except (TypeError, ValueError):
        raise DesignError(None, "band_hz", band_hz, "two numbers [lo, hi] in Hz with 0 <= lo < hi") from None
    if not (0.0 <= lo < hi):
        raise DesignError(None, "band_hz", list(band_hz), "two numbers [lo, hi] in Hz with 0 <= lo < hi")
    return lo, hi


def reduce_model(modal: ModalModel, method: str = "modal", *, n_modes: int = 6, order: int | None = None,
                 tol: float | None = None, outputs: Sequence[str] = DEFAULT_OUTPUTS,
                 inputs: Sequence[str] = INPUT_NAMES, ranking: str = "band",
                 band_hz: Sequence[float] = (0.0, 50.0), static_correction: bool = False,
                 measure: bool = True, rtol: float = 1e-6) -> ReductionResult:
    """Reduce the full linear plant of ``modal``, keeping its rigid-body part exact.

    Parameters
    ----------
    modal : ModalModel
        From :func:`flexctl.plant.modal_analysis`.  Its modes define the reference
        plant ``full_plant(modal)`` of every error and of the static correction: pass
        the complete model (``modal_analysis(fe)``, the 404-state plant) for the exact
        FE plant, whose static compliance the modal sum then matches exactly.
    method : {'modal', 'balanced', 'balanced-band'}
        Modal truncation, balanced truncation of the flexible part, or
        frequency-limited balanced truncation over ``band_hz`` (Gawronski-Juang).
    n_modes : int
        Modal: modes kept, the ``n_rigid`` rigid-body ones included (6: the paper's
        six-mode model, 12 states).
    order : int, optional
        Balanced: total states, the ``2 n_rigid`` exact rigid states included (default 12).
    tol : float, optional
        Balanced: instead of ``order``, keep the flexible Hankel singular values
        above ``tol`` (absolute, as SLICOT AB09MD's TOL).
    outputs : sequence of str
        Any names of :data:`flexctl.plant.fe.OUTPUT_NAMES` (rad, m, strain).
    inputs : sequence of str
        A subset of ``("tau1", "tau2")`` (N m).
    ranking : {'band', 'hinf'}
        Modal: rank vibration modes by frequency band or by their H-infinity norm.
    band_hz : (float, float)
        Band (Hz) of the band ranking, of frequency-limited balancing and of the
        in-band error.
    static_correction : bool
        Add the feedthrough ``D = G_flex(0) - G_flex,r(0)`` so the model matches the
        flexible part's exact DC gain (reported in ``static_correction``).
    measure : bool
        Compute the certified error norms (a few Hamiltonian eigenproblems of the
        size of the full plant); ``False`` leaves ``errors`` as ``None``.
    rtol : float
        Relative accuracy of every H-infinity norm.

    Returns
    -------
    ReductionResult

    Raises
    ------
    DesignError
        For an unknown method, ranking, output or input, or an order out of range.
    """
    if method not in METHODS:
        raise DesignError(None, "method", method, "one of " + ", ".join(repr(m) for m in METHODS))
    band = _check_band(band_hz)
    form = modal_form(modal, outputs, inputs)
    norms = flexible_norms(modal, form, band, rtol) if measure else None
    if method == "modal":
        if ranking not in RANKINGS:
            raise DesignError(None, "ranking", ranking, "one of " + ", ".join(repr(r) for r in RANKINGS))
        if order is not None or tol is not None:
            raise DesignError(None, "order" if order is not None else "tol", order if order is not None else tol,
                              "not used by modal truncation (give n_modes)")
        return _modal(modal, form, n_modes, ranking, band, static_correction, norms)
    return _balanced(modal, form, method, order, tol, band, static_correction, norms)


def _errors_or_none(E, form: ModalForm, band: tuple[float, float], norms) -> ErrorMeasures | None:
    return None if norms is None else measure_errors(E, form, band, norms)


def _state_names(modes: Sequence[int]) -> list[str]:
    return [f"{v}{p}" for p in modes for v in ("z", "dz")]


def _modal(modal: ModalModel, form: ModalForm, n_modes: int, ranking: str, band: tuple[float, float],
           static_correction: bool, norms) -> ReductionResult:
    nr, nf = form.n_rigid, form.flexible.size
    n_modes = count_argument("n_modes", n_modes, int_in_range(nr, nr + nf, "rigid modes included"))
    chosen, table = rank_modes(form, ranking, band, n_modes - nr)
    kept = np.concatenate([form.rigid, chosen]).astype(int)
    discarded = np.setdiff1d(form.flexible, chosen)
    zeta = np.where(modal.omega[kept] > 0, form.zeta, 0.0)
    A, B, C, D = modal_state_matrices(modal.omega[kept], zeta, form.f[kept], form.Omega[:, kept])
    Dsc = modal_dc_gain(form, discarded) if static_correction else None
    if Dsc is not None:
        D = Dsc
    system = block_diag_system([(A, B, C)], D, form.outputs, form.inputs, _state_names(kept))
    cols = np.ravel(np.column_stack([2 * kept, 2 * kept + 1]))
    V = np.zeros((form.n_full_states, cols.size))
    V[cols, np.arange(cols.size)] = 1.0
    Ed = form.mode_system(discarded)
    errors = _errors_or_none(Ed if Dsc is None else _with_d(Ed, -Dsc), form, band, norms)
    sc = None
    if Dsc is not None:
        sc = StaticCorrection(D=Dsc, errors=errors, errors_uncorrected=_errors_or_none(Ed, form, band, norms))
    return ReductionResult(system=system, method="modal", order=system.nstates, n_rigid=nr, outputs=form.outputs,
                           inputs=form.inputs, band_hz=band, projection=Projection(V=V, W=V.copy()),
                           kept_modes=tuple(int(k) for k in kept), ranking=table, ranking_method=ranking,
                           errors=errors, static_correction=sc)


def _with_d(sys: control.StateSpace, D: np.ndarray) -> control.StateSpace:
    return control.ss(sys.A, sys.B, sys.C, D)


def _balanced(modal: ModalModel, form: ModalForm, method: str, order: int | None, tol: float | None,
              band: tuple[float, float], static_correction: bool, norms) -> ReductionResult:
    nr2, nf2 = 2 * form.n_rigid, 2 * form.flexible.size
    if order is not None and tol is not None:
        raise DesignError(None, "tol", tol, "either order or tol, not both")
    r = None
    if tol is not None:
        if not (isinstance(tol, (int, float)) and tol > 0):
            raise DesignError(None, "tol", tol, "a Hankel singular value threshold > 0")
    else:
        order = 12 if order is None else order
        order = count_argument("order", order, int_in_range(nr2, nr2 + nf2, f"{nr2} exact rigid-body states included"))
        r = order - nr2
    band_rad = (2 * np.pi * band[0], 2 * np.pi * band[1]) if method == "balanced-band" else None
    bf = balance_flexible(form, r, tol, band_rad)
    r = bf.A.shape[0]
    if r and np.max(np.linalg.eigvals(bf.A).real) >= 0:
        raise FlexctlNumericalError(
            f"{method} truncation to {r} flexible states gave an unstable reduced model "
            "(frequency-limited balancing does not preserve stability); choose another order or band")
    Dsc = None
    if static_correction:
        dc_r = -bf.C @ la.solve(bf.A, bf.B) if r else 0.0
        Dsc = modal_dc_gain(form, form.flexible) - dc_r
    p, m = form.C.shape[0], form.B.shape[1]
    D = np.zeros((p, m)) if Dsc is None else Dsc
    states = _state_names(form.rigid) + [f"xb{i + 1}" for i in range(r)]
    system = block_diag_system([form.rigid_matrices(), (bf.A, bf.B, bf.C)], D, form.outputs, form.inputs, states)
    V = np.zeros((form.n_full_states, nr2 + r))
    W = np.zeros_like(V)
    V[:nr2, :nr2] = W[:nr2, :nr2] = np.eye(nr2)
    V[nr2:, nr2:] = bf.Tr / form.scale[:, None]
    W[nr2:, nr2:] = (bf.Tl * form.scale[None, :]).T
    hsv = bf.hsv
    bound = 2.0 * float(np.sum(hsv[r:])) if method == "balanced" else None
    zeros = np.zeros((p, m))
    errors = _errors_or_none(error_system(form, bf.A, bf.B, bf.C, D), form, band, norms)
    sc = None
    if Dsc is not None:
        sc = StaticCorrection(D=Dsc, errors=errors, errors_uncorrected=_errors_or_none(
            error_system(form, bf.A, bf.B, bf.C, zeros), form, band, norms))
    return ReductionResult(system=system, method=method, order=nr2 + r, n_rigid=form.n_rigid, outputs=form.outputs,
                           inputs=form.inputs, band_hz=band, projection=Projection(V=V, W=W), hsv=hsv,
                           hinf_bound=bound, errors=errors, static_correction=sc,
                           gramian_residuals=bf.residuals)
