"""The pipeline of one controller design: plant -> reduction -> synthesis -> verification.

A loaded design (:class:`~flexctl.spec.DesignSpec`, from :func:`flexctl.design.load_design`)
goes through these functions, the one route from a design to its results that the command
line, the report, sweeps, tuning and export all take:

* :func:`modal_for` -- the complete modal model of an arm (the plant);
* :func:`check_design` -- the checks of a design that need that model (bad input: a
  :class:`~flexctl.exceptions.DesignError`, as the loader's);
* :func:`reduce_for` -- the design model the design's ``[reduction]`` table asks for;
* :func:`synthesize` -- the design's controller on that model;
* :func:`verify_design` -- the controller verified on the reduced, full linear and full
  nonlinear plants.

Data flows one way: the numerical packages (:mod:`flexctl.plant`, :mod:`flexctl.reduction`,
:mod:`flexctl.synthesis`, :mod:`flexctl.verification`) take models as arguments and never
import this module or the loader; this module hands each step the output of the one before.

The models a run reuses live in a :class:`ModelCache` that the caller creates and passes to
each function (the report shares one between its stages, its designs' scenario sets and its
export bundle, ``flexctl verify`` and each tuning worker have their own).  Without one
(``cache=None``) a function computes what it needs for that call alone.

The modal analysis, the reduction and the synthesis run with one BLAS thread
(:func:`~flexctl._blas.single_threaded_blas`): a multi-threaded BLAS splits its sums by thread
count, and the eigenvectors, the design model and the controller would change with the machine.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import TYPE_CHECKING, Callable, Sequence, TypeVar

from ._blas import single_threaded_blas
from .exceptions import DesignError, SynthesisError
from .spec import DesignSpec, design_outputs

if TYPE_CHECKING:
    from .params import ArmParams
    from .dynamics.corotational import CorotationalArm
    from .dynamics.nonlinear import NonlinearArm
    from .plant.modal import ModalModel
    from .reduction import ReductionResult
    from .synthesis.controller import Controller
    from .verification.harness import VerificationResult

_T = TypeVar("_T")

__all__ = ["ModelCache", "modal_for", "check_design", "reduce_for", "synthesize", "synthesizer", "verify_design"]


class ModelCache:
    """The complete modal model and the full nonlinear plant of each arm a run meets, built once.

    The modal model (an eigen-solve of the 202-coordinate FE model for the seed arm) is what
    the reduction, the H-infinity weight, the static correction, the full linear plant and the
    margins of one design all read; a scenario set has one arm per scenario.  The nonlinear
    plant (:meth:`nonlinear`) is what every design's run on the full nonlinear plant of that
    arm integrates.

    Parameters
    ----------
    maxsize : int
        Arms kept; the least recently used is dropped beyond it.

    Examples
    --------
    >>> from flexctl import load_arm
    >>> from flexctl.pipeline import ModelCache
    >>> cache = ModelCache()
    >>> arm = load_arm("designs/seed_arm.toml")
    >>> cache.modal(arm) is cache.modal(arm), len(cache)
    (True, 1)
    """

    def __init__(self, maxsize: int = 64):
        if maxsize < 1:
            raise ValueError(f"maxsize={maxsize!r}: must be at least 1")
        self.maxsize = int(maxsize)
        self._modal: OrderedDict[ArmParams, ModalModel] = OrderedDict()
        self._nonlinear: OrderedDict[ArmParams, CorotationalArm | NonlinearArm] = OrderedDict()

    def modal(self, arm: "ArmParams") -> "ModalModel":
        """The complete modal model of ``arm``: every mode of its FE model.

        Parameters
        ----------
        arm : ArmParams
            The arm (frozen, compared by value: two equal arms share one model).

        Returns
        -------
        ModalModel
            ``modal_analysis(build_fe_model(arm))``, computed on the first call.

        Examples
        --------
        >>> from flexctl import load_arm
        >>> from flexctl.pipeline import ModelCache
        >>> arm = load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
        >>> cache = ModelCache()
        >>> len(cache.modal(arm).frequencies_hz), cache.modal(arm.with_()) is cache.modal(arm)   # 4 * 4 + 2 modes
        (18, True)
        """
        def build() -> "ModalModel":
            from .plant import build_fe_model, modal_analysis

            with single_threaded_blas():    # eigenvectors independent of the BLAS thread count
                return modal_analysis(build_fe_model(arm))

        return self._kept(self._modal, arm, build)

    def nonlinear(self, arm: "ArmParams") -> "CorotationalArm | NonlinearArm":
        """The full nonlinear plant of ``arm`` that verification integrates.

        A built plant holds only the arm's constant matrices (its integrator holds the state of
        a run, and no run writes into the plant), so every run on ``arm`` shares it.

        Parameters
        ----------
        arm : ArmParams
            The arm (frozen, compared by value: two equal arms share one plant).

        Returns
        -------
        CorotationalArm or NonlinearArm
            ``build_plant(arm, NONLINEAR_MODEL)`` (:mod:`flexctl.dynamics.corotational`,
            :data:`flexctl.verification.harness.NONLINEAR_MODEL`), built on the first call with
            one BLAS thread, as :func:`flexctl.verification.harness.run_verification` builds it.

        Examples
        --------
        >>> from flexctl import load_arm
        >>> from flexctl.pipeline import ModelCache
        >>> arm = load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
        >>> cache = ModelCache()
        >>> cache.nonlinear(arm).ndof, cache.nonlinear(arm.with_()) is cache.nonlinear(arm)   # 6 * 4 + 2
        (26, True)
        """
        def build() -> "CorotationalArm | NonlinearArm":
            from .verification.harness import build_nonlinear_plant

            return build_nonlinear_plant(arm)

        return self._kept(self._nonlinear, arm, build)

    def kept(self, kind: str, arm: "ArmParams") -> "ModalModel | CorotationalArm | NonlinearArm | None":
        """The model of ``arm`` this cache holds, without building one.

        Parameters
        ----------
        kind : {'modal', 'nonlinear'}
            :meth:`modal` or :meth:`nonlinear`.
        arm : ArmParams

        Returns
        -------
        ModalModel, CorotationalArm, NonlinearArm or None
            None when it is not held.

        Examples
        --------
        >>> from flexctl import load_arm
        >>> from flexctl.pipeline import ModelCache
        >>> arm = load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
        >>> cache = ModelCache()
        >>> before = cache.kept("modal", arm)
        >>> model = cache.modal(arm)
        >>> before is None, cache.kept("modal", arm) is model
        (True, True)
        """
        return self._store(kind).get(arm)

    def keep(self, kind: str, arm: "ArmParams", model: "ModalModel | CorotationalArm | NonlinearArm") -> None:
        """Hold ``model``, built elsewhere (e.g. in a worker process forked from this one), as the
        :meth:`modal` model or the :meth:`nonlinear` plant of ``arm``.

        Parameters
        ----------
        kind : {'modal', 'nonlinear'}
        arm : ArmParams
        model : ModalModel, CorotationalArm or NonlinearArm
            What :meth:`modal` or :meth:`nonlinear` builds for ``arm``.

        Examples
        --------
        >>> from flexctl import load_arm
        >>> from flexctl.pipeline import ModelCache
        >>> arm = load_arm("designs/seed_arm.toml").with_(elements_per_link=4)
        >>> built, cache = ModelCache().modal(arm), ModelCache()
        >>> cache.keep("modal", arm, built)
        >>> cache.modal(arm) is built
        True
        """
        self._put(self._store(kind), arm, model)

    def _store(self, kind: str) -> "OrderedDict":
        if kind == "modal":
            return self._modal
        if kind == "nonlinear":
            return self._nonlinear
        raise ValueError(f"kind={kind!r}: must be 'modal' or 'nonlinear'")

    def _kept(self, store: "OrderedDict[ArmParams, _T]", arm: "ArmParams", build: "Callable[[], _T]") -> "_T":
        """``store[arm]``, built by ``build()`` on a miss; the least recently used entry beyond
        :attr:`maxsize` is dropped."""
        found = store.get(arm)
        if found is not None:
            store.move_to_end(arm)
            return found
        value = build()
        self._put(store, arm, value)
        return value

    def _put(self, store: "OrderedDict[ArmParams, _T]", arm: "ArmParams", value: "_T") -> None:
        """``store[arm] = value`` as the most recently used entry; the least recently used one
        beyond :attr:`maxsize` is dropped."""
        store[arm] = value
        store.move_to_end(arm)
        if len(store) > self.maxsize:
            store.popitem(last=False)

    @classmethod
    def or_new(cls, cache: "ModelCache | None") -> "ModelCache":
        """``cache``, or a new cache of one arm for a single call when it is None.

        Parameters
        ----------
        cache : ModelCache or None
            The caller's cache, if it keeps one.

        Returns
        -------
        ModelCache
            ``cache`` itself, or a fresh ``ModelCache(maxsize=1)``.

        Examples
        --------
        >>> from flexctl.pipeline import ModelCache
        >>> mine = ModelCache()
        >>> ModelCache.or_new(mine) is mine, ModelCache.or_new(None).maxsize
        (True, 1)
        """
        return cls(maxsize=1) if cache is None else cache

    def clear(self) -> None:
        """Forget every model and plant.

        Examples
        --------
        >>> from flexctl import load_arm
        >>> from flexctl.pipeline import ModelCache
        >>> cache = ModelCache()
        >>> _ = cache.modal(load_arm("designs/seed_arm.toml").with_(elements_per_link=4))
        >>> cache.clear()
        >>> len(cache)
        0
        """
        self._modal.clear()
        self._nonlinear.clear()

    def __len__(self) -> int:
        """Modal models kept."""
        return len(self._modal)


def modal_for(arm: "ArmParams", cache: ModelCache | None = None) -> "ModalModel":
    """The complete modal model of ``arm``.

    Parameters
    ----------
    arm : ArmParams
        The arm.
    cache : ModelCache, optional
        Where the model is kept; without one it is computed afresh.

    Returns
    -------
    ModalModel
        Every mode of the arm's FE model (202 for the seed arm).

    Examples
    --------
    >>> from flexctl import load_arm
    >>> from flexctl.pipeline import ModelCache, modal_for
    >>> cache = ModelCache()
    >>> len(modal_for(load_arm("designs/seed_arm.toml"), cache).frequencies_hz)
    202
    """
    return ModelCache.or_new(cache).modal(arm)


def check_design(spec: DesignSpec, cache: ModelCache | None = None) -> None:
    """The checks of ``spec`` that need its arm's natural frequencies.

    A modal reduction keeps at least the ``reduction.modes`` lowest modes; the highest of them
    must lie below the Nyquist frequency ``1 / (2 sample_time)``.  :func:`reduce_for` runs this
    check, and so does every command that validates a design without reducing it.

    Parameters
    ----------
    spec : DesignSpec
        The design (its ``arm``, ``reduction`` and ``sample_time`` are read).
    cache : ModelCache, optional
        Where the arm's modal model is kept; without one it is computed for this call.

    Raises
    ------
    DesignError
        Naming ``design.sample_time``, the largest sample time allowed and the mode's frequency.

    Examples
    --------
    >>> from flexctl import load_design
    >>> from flexctl.pipeline import ModelCache, check_design
    >>> check_design(load_design("designs/lqg.toml"), ModelCache()) is None
    True
    """
    if spec.reduction.method == "modal":
        _check_kept_modes(spec, modal_for(spec.arm, cache).frequencies_hz)


def _check_kept_modes(spec: DesignSpec, frequencies_hz: Sequence[float]) -> None:
    n, dt = spec.reduction.modes, spec.sample_time
    f = frequencies_hz[:min(n, len(frequencies_hz) - 1)]
    nyquist = 0.5 / dt
    if len(f) == n and f[-1] >= nyquist:
        raise DesignError(spec.file, "design.sample_time", dt,
                          f"must be below 1 / (2 f) = {0.5 / f[-1]:.3g} s: the Nyquist frequency "
                          f"{nyquist:g} Hz lies below the highest of the {n} kept modes "
                          f"(at least {f[-1]:.4g} Hz)")


def reduce_for(spec: DesignSpec, cache: ModelCache | None = None) -> "ReductionResult":
    """The design model of ``spec``: its ``[reduction]`` applied to the arm's modal model.

    Parameters
    ----------
    spec : DesignSpec
        The design (its ``arm``, ``reduction`` and measured outputs are read).
    cache : ModelCache, optional
        Where the arm's modal model is kept; without one it is computed for this call.

    Returns
    -------
    ReductionResult
        Outputs :func:`~flexctl.spec.design_outputs`; the certified error norms are not
        measured (they belong to the reduction report, not to synthesis).

    Raises
    ------
    DesignError
        When the sample time is too long for the kept modes (:func:`check_design`).

    Examples
    --------
    >>> from flexctl import load_design
    >>> from flexctl.pipeline import ModelCache, reduce_for
    >>> reduce_for(load_design("designs/lqg.toml"), ModelCache()).system.nstates
    12
    """
    from .reduction import reduce_model

    r = spec.reduction
    kwargs: dict = {"outputs": design_outputs(spec), "measure": False, "static_correction": r.static_correction}
    if r.method == "modal":
        kwargs.update(n_modes=r.modes, ranking=r.ranking, band_hz=r.band_hz)
    else:
        kwargs.update(order=r.order, band_hz=r.band_hz)
    modal = modal_for(spec.arm, cache)
    if r.method == "modal":
        _check_kept_modes(spec, modal.frequencies_hz)
    with single_threaded_blas():
        return reduce_model(modal, method=r.method, **kwargs)


def synthesizer(kind: str) -> Callable[[DesignSpec, "ReductionResult", "ModalModel"], "Controller"]:
    """The synthesis function of controller ``kind``.

    Parameters
    ----------
    kind : {'lqg', 'hinf', 'mpc'}
        ``DesignSpec.controller``.

    Returns
    -------
    callable
        ``synthesize(spec, reduced, modal) -> Controller`` of :mod:`flexctl.synthesis.lqg`,
        :mod:`~flexctl.synthesis.hinf` or :mod:`~flexctl.synthesis.mpc` (imported on first use);
        the H-infinity one also takes ``modal_of`` (the scenario arms' modal models, :func:`synthesize`).

    Raises
    ------
    ValueError
        For another ``kind`` (a loaded design has one of the three).

    Examples
    --------
    >>> from flexctl.pipeline import synthesizer
    >>> synthesizer("lqg").__module__
    'flexctl.synthesis.lqg'
    """
    if kind == "lqg":
        from .synthesis.lqg import synthesize as run
    elif kind == "hinf":
        from .synthesis.hinf import synthesize as run
    elif kind == "mpc":
        from .synthesis.mpc import synthesize as run
    else:
        raise ValueError(f"controller {kind!r}: must be one of 'lqg', 'hinf', 'mpc'")
    return run


def synthesize(spec: DesignSpec, reduced: "ReductionResult | None" = None,
               cache: ModelCache | None = None) -> "Controller":
    """The controller of ``spec``, designed on its design model.

    Parameters
    ----------
    spec : DesignSpec
        The design (controller kind and settings, measurements, sample time, limits).
    reduced : ReductionResult, optional
        The design model (default :func:`reduce_for` of ``spec``).
    cache : ModelCache, optional
        Where the arm's modal model is kept; without one it is computed once for this call.  An
        H-infinity design reads the scenario arms' modal models from it too (``[hinf] w3_plants =
        "uncertainty"``: its W3 bounds the error envelope over them), so the report, which shares
        one cache with the scenario verification, builds each arm once.

    Returns
    -------
    Controller
        ``spec.controller``'s synthesis on ``reduced``.

    Raises
    ------
    SynthesisError
        When the synthesis finds no stabilizing controller.
    DesignError
        For settings inconsistent with the design model.

    Examples
    --------
    >>> from flexctl import load_design
    >>> from flexctl.pipeline import ModelCache, synthesize
    >>> synthesize(load_design("designs/lqg.toml"), cache=ModelCache()).kind
    'lqg'
    """
    cache = ModelCache.or_new(cache)
    if reduced is None:
        reduced = reduce_for(spec, cache)
    run = synthesizer(spec.controller)      # imported first: the block then limits the solvers' BLAS too
    modal = modal_for(spec.arm, cache)
    try:
        with single_threaded_blas():
            if spec.controller == "hinf":
                return run(spec, reduced, modal, modal_of=cache.modal)
            return run(spec, reduced, modal)
    except SynthesisError as exc:       # the command line names the file (flexctl.cli.main)
        if exc.file is None:
            exc.file = spec.file
        raise


def verify_design(spec: DesignSpec, controller: "Controller", plants: Sequence[str] | None = None, *,
                  reduced: "ReductionResult | None" = None,
                  cache: ModelCache | None = None) -> "dict[str, VerificationResult]":
    """``controller`` verified with the design's maneuver, noise, limits and requirements.

    Parameters
    ----------
    spec : DesignSpec
        The design.
    controller : Controller
        Usually :func:`synthesize` of ``spec``.
    plants : sequence of {'reduced', 'linear', 'nonlinear'}, optional
        Default all three.
    reduced : ReductionResult, optional
        The design model (default :func:`reduce_for` of ``spec``).
    cache : ModelCache, optional
        Where the arm's modal model and nonlinear plant are kept; without one they are built
        once for this call.

    Returns
    -------
    dict of str to VerificationResult
        One result per plant, sharing the reference, the reduced baseline and the
        closed-loop eigen-analysis (:func:`flexctl.verification.harness.verify_all`).

    Raises
    ------
    ValueError
        For an unknown plant name.

    Examples
    --------
    >>> from flexctl import load_design
    >>> from flexctl.pipeline import ModelCache, synthesize, verify_design
    >>> spec, cache = load_design("designs/lqg.toml"), ModelCache()
    >>> results = verify_design(spec, synthesize(spec, cache=cache), ("reduced", "linear"), cache=cache)
    >>> sorted(results), results["linear"].plant
    (['linear', 'reduced'], 'linear')
    """
    from .verification import PLANTS
    from .verification.harness import verify_all

    plants = PLANTS if plants is None else tuple(plants)
    cache = ModelCache.or_new(cache)
    reduced = reduce_for(spec, cache) if reduced is None else reduced
    modal = modal_for(spec.arm, cache) if any(p != "reduced" for p in plants) else None
    nonlinear = cache.nonlinear(spec.arm) if "nonlinear" in plants else None
    return verify_all(spec, controller, plants, reduced=reduced, modal=modal, nonlinear=nonlinear)
