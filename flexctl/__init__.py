"""flexctl: control design for flexible-link robot manipulators.

Pipeline: design file -> ArmParams -> FE model -> modal model
-> full plant -> reducer -> synthesis -> verification -> report.

The public API (:mod:`flexctl.api`, :mod:`flexctl.settings`, :mod:`flexctl.results`) is
loaded on first use of a name, so that ``import flexctl`` and the command line's start-up
load none of the numerical libraries::

    import flexctl
    arm = flexctl.load_arm("designs/seed_arm.toml")
    modal = flexctl.modal_analysis(flexctl.build_fe_model(arm))
    G = flexctl.full_plant(modal)
"""
from ._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("load_arm", "build_fe_model", "modal_analysis", "full_plant", "reduce_model", "lqg", "hinf",
                     "mpc", "reference", "verify", "load_design", "run_report", "DESIGN_OUTPUTS"), "api"),
    **dict.fromkeys(("LQGSettings", "HinfSettings", "MPCSettings"), "settings"),
    **dict.fromkeys(("Verification", "Check"), "results"),
    **dict.fromkeys(("ManeuverSpec", "Requirements", "VerificationSettings"), "spec"),
    "ArmParams": "params",
    "Controller": "synthesis.controller",
    "Reference": "verification.reference",
    "DesignError": "exceptions", "SynthesisError": "exceptions",
}
__all__ = ["__version__", *_EXPORTS]
_exported, _dir = lazy_exports(__name__, _EXPORTS)


def __dir__() -> list[str]:
    return sorted({*_dir(), "__version__"})


def __getattr__(name: str):
    # the version is read from the installed metadata on first use: importing
    # importlib.metadata costs more than the rest of the command line's start-up
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("flexctl")
        except PackageNotFoundError:  # pragma: no cover - source tree without install
            return "0.0.0+unknown"
    return _exported(name)
