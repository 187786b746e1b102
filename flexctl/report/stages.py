"""The pipeline stages of a design report: each runs a stage's public functions and
returns its result and its sections.

A stage is ``Stage(key, title, run)`` with ``run(ctx) -> (result, [Section, ...])``.
Anything a stage raises is shown as *error* by the driver (:mod:`flexctl.report.pipeline`)
and the stages that need its result are *skipped*.  The design's models come from
:mod:`flexctl.pipeline` through a :class:`~flexctl.pipeline.ModelCache`; results go
through the on-disk cache (:class:`~flexctl.report.cache.Cache`), keyed by their exact inputs.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from ..pipeline import ModelCache, reduce_for, synthesize
from ..spec import design_outputs
from ._section import Figure, Section
from .cache import Cache, input_hash
from .designs import ReportInput

if TYPE_CHECKING:
    from ..reduction import ReductionResult
    from ..spec import DesignSpec

__all__ = ["Context", "Stage", "STAGES", "CONVERGENCE_ELEMENTS", "CONVERGENCE_PULSE_ELEMENTS", "run_stage",
           "stage_inputs", "stage_key", "StoredModels"]


class StoredModels(ModelCache):
    """A :class:`~flexctl.pipeline.ModelCache` whose models are kept in the on-disk cache too: the
    checks of the designs (:func:`~flexctl.pipeline.check_design`, each arm's natural
    frequencies) read them there on a later run instead of solving the eigenproblem again.

    Parameters
    ----------
    store : Cache
        The run's on-disk cache (stage ``modal``, keyed by the arm and the code of
        :meth:`ModelCache.modal <flexctl.pipeline.ModelCache.modal>`).
    maxsize : int
        Arms kept in memory: a report meets the nominal arm of each design and every scenario arm
        of its uncertainty set (49 for the shipped designs' set, below 0.4 MB of modal model and
        0.8 MB of nonlinear plant each for the seed arm), which the designs on one arm share.
    """

    def __init__(self, store: Cache, maxsize: int = 256):
        super().__init__(maxsize)
        self.store = store

    def modal(self, arm):
        """The complete modal model of ``arm``: from memory, else from disk, else computed (and stored)."""
        if arm not in self._modal:
            model, _ = self.store.get_or_compute("modal", arm, lambda: ModelCache.modal(self, arm), ModelCache.modal)
            self._modal.setdefault(arm, model)
            if len(self._modal) > self.maxsize:
                self._modal.popitem(last=False)
        return ModelCache.modal(self, arm)


@dataclass
class Context:
    """What the stages of one design share: its input, the on-disk cache, the cache of its
    models (a new one unless given: the report passes one for all its designs), the results so far."""

    inp: ReportInput
    cache: Cache
    models: ModelCache = field(default_factory=ModelCache)
    results: dict[str, Any] = field(default_factory=dict)
    bar: Any = None

    @property
    def spec(self) -> DesignSpec:
        return self.inp.spec

    def spec_key(self) -> dict[str, Any]:
        """Every field of the design spec that can change a result of the stages before the harder
        scenario set's: the file name is only a label, and the ``[stress]`` set is read by its own
        stage only (:meth:`stress_key`), so that changing it recomputes that stage alone."""
        from dataclasses import fields

        return {f.name: getattr(self.spec, f.name) for f in fields(self.spec) if f.name not in ("file", "stress")}

    def stress_key(self) -> tuple[Any, ...]:
        """What the harder set's study is computed from: :meth:`spec_key` (the controller, the
        arm, the verification) and the ``[stress]`` set."""
        return (self.spec_key(), self.spec.stress)

    def reduction_key(self) -> tuple[Any, ...]:
        """What the design model is computed from: the arm, the ``[reduction]`` table and the
        measured outputs."""
        return (self.spec.arm, self.spec.reduction, design_outputs(self.spec))

    def design_model(self) -> ReductionResult:
        """The reduction result the controller is designed on (the reduction stage's result)."""
        return self.results["reduction"]

    def cached(self, stage: str, inputs: Any, compute: Callable[[], Any], code: Any) -> Any:
        """``compute()`` through the cache, keyed by ``inputs`` and the source of ``code`` (the
        function that computes the result, with every flexctl module it can load)."""
        value, hit = self.cache.get_or_compute(stage, inputs, compute, code)
        if hit:
            self.mark_hit(stage)
        return value

    def mark_hit(self, stage: str) -> None:
        self.results.setdefault("_hits", set()).add(stage)


@dataclass(frozen=True)
class Stage:
    """One pipeline stage: ``run(ctx) -> (result, [Section, ...])``.

    ``needs`` are the stages whose results it reads; ``controller`` is True for the
    stages that exist only for controller designs; ``reads(ctx)`` is the part of the design
    its result and sections are computed from (None: the whole design).
    """

    key: str
    title: str
    run: Callable[[Context], tuple[Any, list[Section]]]
    needs: tuple[str, ...] = ()
    controller: bool = False
    steps: int = 1
    reads: Callable[[Context], Any] | None = None


# ----------------------------------------------------------------------------- stages
def _plant(ctx: Context) -> tuple[Any, list[Section]]:
    from .plant_checks import plant_stage
    from .sections import section_plant

    res = ctx.cached("plant", ctx.inp.arm, lambda: plant_stage(ctx.inp.arm), plant_stage)
    return res, [section_plant(res, ctx.inp.arm.source)]


#: Meshes of the convergence study (None: the study's defaults, 2-100 elements per link).
CONVERGENCE_ELEMENTS: tuple[int, ...] | None = None
#: Meshes of the study's pulse-response figure (None: the paper's 4, 6, 10, 40, 50, 100).
CONVERGENCE_PULSE_ELEMENTS: tuple[int, ...] | None = None


def _convergence(ctx: Context) -> tuple[Any, list[Section]]:
    from ..plant.convergence import DEFAULT_ELEMENTS, PAPER_PULSE_ELEMENTS, convergence_study
    from .sections import section_convergence

    elements = tuple(DEFAULT_ELEMENTS if CONVERGENCE_ELEMENTS is None else CONVERGENCE_ELEMENTS)
    pulse = tuple(PAPER_PULSE_ELEMENTS if CONVERGENCE_PULSE_ELEMENTS is None else CONVERGENCE_PULSE_ELEMENTS)
    study = ctx.cached("convergence", (ctx.inp.arm, elements, pulse),
                       lambda: convergence_study(ctx.inp.arm, elements, pulse_elements=pulse), convergence_study)
    return study, [section_convergence(study, ctx.inp.arm.elements_per_link)]


def _reduction(ctx: Context) -> tuple[Any, list[Section]]:
    from ..reduction.curves import reduction_curves
    from ..reduction.figures import reduction_figures
    from .sections.reduction import section_reduction

    spec = ctx.spec
    key = ctx.reduction_key()
    red = ctx.cached("reduction", key, lambda: reduce_for(spec, ctx.models), reduce_for)
    curves = ctx.cached("reduction-curves", key, lambda: reduction_curves(ctx.models.modal(spec.arm), [red]),
                        (reduction_curves, reduce_for))
    with tempfile.TemporaryDirectory() as tmp:
        figures = [Figure(p.stem, p.read_bytes(), _REDUCTION_CAPTIONS.get(p.stem, p.stem.replace("_", " ")))
                   for p in reduction_figures(curves, Path(tmp))]
    return red, [section_reduction(red, spec, figures)]


_REDUCTION_CAPTIONS = {
    "fig07_single_modes": "Tip displacement per joint-1 torque (G31), full model and the rigid-body part plus "
                          "one vibration mode at a time (paper Fig. 7)",
    "fig08_six_mode": "Tip displacement per joint-1 torque (G31), full model and the reduced design model (paper Fig. 8)",
    "fig09_k_modes": "Tip displacement per joint-1 torque (G31), reduced models with 1 to 4 vibration modes "
                     "(paper Fig. 9)",
    "fig10_pulse": "Tip response to a 0.01 N m, 0.1 s joint-1 torque pulse: full and reduced models (paper Fig. 10)",
    "hsv": "Hankel singular values of the flexible part (kept and discarded)",
}


def _synthesis(ctx: Context) -> tuple[Any, list[Section]]:
    from ..verification.robustness import compare_robustness
    from .sections.synthesis import section_controller

    spec = ctx.spec
    red = ctx.design_model()
    ctrl = ctx.cached("synthesis", ctx.spec_key(), lambda: synthesize(spec, red, ctx.models), synthesize)
    robustness, note = None, ""
    if ctrl.lti is None and getattr(ctrl.factory, "linear_equivalent", None) is None:
        note = "not available: the controller has no LTI form"
    else:
        try:        # margins on the reduced model and the full plant (+ H-infinity norms); cached
            robustness = ctx.cached("robustness", ctx.spec_key(),
                                    lambda: compare_robustness(spec, ctrl, red, ctx.models.modal(spec.arm)),
                                    (compare_robustness, synthesize))
        except Exception as exc:        # margins are an extra; their failure is shown, not fatal
            note = f"could not be computed: {type(exc).__name__}: {exc}"
    return ctrl, [section_controller(ctrl, spec, note, robustness)]


def _verification(ctx: Context) -> tuple[Any, list[Section]]:
    from .sections.verification import run_verification

    return run_verification(ctx)


def _scenarios(ctx: Context) -> tuple[Any, list[Section]]:
    from .sections.scenarios import run_scenarios

    return run_scenarios(ctx)


def _stress(ctx: Context) -> tuple[Any, list[Section]]:
    from .sections.scenarios import run_stress

    return run_stress(ctx)


def _stress_reads(ctx: Context) -> tuple[Any, ...]:
    """The output of the harder set's stage (result and section) is computed from: what any
    design stage's is (:func:`stage_inputs`), the ``[stress]`` set included."""
    return (str(ctx.inp.path), ctx.inp.name, ctx.inp.arm, ctx.stress_key(), ctx.spec.file)


def _export(ctx: Context) -> tuple[Any, list[Section]]:
    from .sections.export import run_export

    return run_export(ctx)


def _arm(ctx: Context) -> Any:
    return ctx.inp.arm


STAGES: tuple[Stage, ...] = (
    Stage("plant", "Plant and validation", _plant, reads=_arm),
    Stage("convergence", "Mesh convergence", _convergence, reads=_arm),
    Stage("reduction", "Reduction", _reduction, (), True, reads=Context.reduction_key),
    Stage("synthesis", "Controller", _synthesis, ("reduction",), True),
    Stage("verification", "Verification", _verification, (), True, steps=3),
    Stage("scenarios", "Robustness: uncertainty scenarios", _scenarios, ("synthesis",), True),
    Stage("stress", "Robustness: harder set (reported)", _stress, ("synthesis",), True, reads=_stress_reads),
    Stage("export", "Export bundle", _export, ("synthesis",), True),
)


def _plain(v: Any) -> bool:
    return isinstance(v, (int, float, str, type(None))) or isinstance(v, tuple) and all(_plain(x) for x in v)


def _module_settings(fn: Callable) -> dict[str, Any]:
    """The upper-case settings of the module defining ``fn`` (e.g. the convergence meshes): numbers,
    text, None and tuples of them (not the stage table, whose functions print their address)."""
    import sys

    mod = sys.modules.get(getattr(fn, "__module__", ""), None)
    return {k: v for k, v in vars(mod).items() if k.isupper() and _plain(v)} if mod is not None else {}


def _complete(value: tuple[Any, list[Section]]) -> bool:
    """A stage output worth keeping: no section failed or was skipped, every figure held in memory."""
    return all(s.status not in ("error", "missing", "skipped") and
               all(not isinstance(f.png, Path) for f in getattr(s, "figures", ())) for s in value[1])


def stage_inputs(ctx: Context, st: Stage) -> tuple[Any, ...]:
    """What the output of stage ``st`` (result and sections) is computed from, besides its code.

    A stage that says what it reads of the design (``st.reads``: the arm for the plant stages,
    the arm, ``[reduction]`` and outputs for the reduction) is keyed by that and the arm file the
    page names, so the designs on one arm share it; any other by the whole spec and the design's
    file and report names.  The stage module's settings (upper-case constants) are part of it.
    """
    settings = _module_settings(st.run)
    if st.reads is not None:
        return (ctx.inp.arm.source, st.reads(ctx), settings)
    return (str(ctx.inp.path), ctx.inp.name, ctx.inp.arm, ctx.inp.arm.source,
            ctx.spec_key() if ctx.spec is not None else None, getattr(ctx.spec, "file", None), settings)


def stage_key(ctx: Context, st: Stage) -> str:
    """The cache key of the output of ``st``: :func:`stage_inputs` and the source of ``st.run``
    (:func:`~flexctl.report.cache.code_fingerprint`: the renderers of its sections included)."""
    return input_hash(f"stage-{st.key}", stage_inputs(ctx, st), st.run)


def run_stage(ctx: Context, st: Stage) -> tuple[Any, list[Section]]:
    """``st.run(ctx)``: its result and sections from the cache when nothing they depend on changed
    (:func:`stage_key`); the results the stage computes are cached on their own, narrower keys
    too, so a change of the page code only redraws the page.  An output with a failed, skipped or
    unverified section is not kept.
    """
    value, hit = ctx.cache.get_or_compute(f"stage-{st.key}", stage_inputs(ctx, st), lambda: st.run(ctx), st.run,
                                          keep=_complete)
    if hit:
        ctx.mark_hit(st.key)
    return value
