import os

# One BLAS thread: on this 2-core shared machine two OpenBLAS threads make the
# 400-800 state eigenproblems up to 10x slower under load (measured 12.4 s vs 1.0 s).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# every subprocess a test starts (benchmark scripts, the CLI) imports this checkout's package,
# not another copy installed in site-packages
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                                          if p and p != str(ROOT)])
SEED = ROOT / "designs" / "seed_arm.toml"


def one_line_error(capsys, argv: list[str], *fragments: str) -> str:
    """Run the CLI with ``argv``: exit code 2 and one line on stderr, no traceback, holding every one
    of ``fragments``; returns that line."""
    from flexctl.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:                   # argparse's own errors exit 2 with one line
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in err, (f, err)
    return err


@pytest.fixture(scope="session")
def seed_arm():
    from flexctl.params import load_arm

    return load_arm(SEED)


@pytest.fixture(scope="session")
def loaded_arm(seed_arm):
    """The seed arm with every concentrated mass (payload, hub, joint-2 motor)."""
    from nonlinear_helpers import EXTRAS

    return seed_arm.with_(**EXTRAS)


@pytest.fixture(scope="session")
def seed_fe(seed_arm):
    from flexctl.plant import build_fe_model

    return build_fe_model(seed_arm)


@pytest.fixture(scope="session")
def seed_modal(seed_fe):
    from flexctl.plant import modal_analysis

    return modal_analysis(seed_fe)


@pytest.fixture(scope="session")
def golden_designs():
    """The stored verification summaries of every shipped design (``tests/golden/metrics.json``,
    keyed by design file name, then plant).  ``tests/test_golden.py`` recomputes each entry through
    the pipeline and compares it at 1e-12, so a test asserting on a stored entry asserts on what the
    code computes, without running the plant again."""
    import json

    return json.loads((Path(__file__).resolve().parent / "golden" / "metrics.json").read_text())["designs"]
