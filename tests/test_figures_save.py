"""The one figure saver: save_png writes the PNG bytes ``savefig(bbox_inches="tight")`` writes (the
same image size and pixels, no metadata) and renders the figure once; the plant, convergence and
reduction figures saved through it are byte for byte those matplotlib's own tight box gives."""
import io

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

import flexctl.plant.figures as plant_figures
import flexctl.reduction.figures as reduction_figures_module
from flexctl._figures import PNG_METADATA, save_png
from flexctl.plant import build_fe_model, modal_analysis
from flexctl.plant.convergence import convergence_study
from flexctl.reduction import reduce_model
from flexctl.reduction.curves import reduction_curves

DPI = 110


def _reference(fig, target) -> None:
    """matplotlib's own tight crop: a draw to lay out and measure, then the rendering draw."""
    fig.savefig(target, format="png", dpi=DPI, bbox_inches="tight", metadata=PNG_METADATA)


def _figure(layout):
    """Two log-frequency panels sharing their axes, a legend beside the second one and one under
    the whole figure, a suptitle: text outside the axes on three sides."""
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 3.0), sharex=True, sharey=True, layout=layout)
    f = np.geomspace(0.1, 200.0, 1500)
    for k, ax in enumerate(axes):
        ax.semilogx(f, -20 * np.log10(np.abs(1 - (f / (3.0 + k)) ** 2) + 0.05), label="resonant response, light damping")
        ax.semilogx(f, -40 * np.log10(1 + f), "--", label="high-frequency asymptote, -40 dB per decade")
        ax.grid(True, which="both", lw=0.3)
        ax.set_xlabel("frequency (Hz)")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center" if layout == "constrained" else "upper center",
               bbox_to_anchor=None if layout == "constrained" else (0.5, 0.0), ncol=2, frameon=False)
    fig.suptitle("two panels")
    return fig


@pytest.mark.parametrize("layout", [None, "constrained"])
def test_save_png_is_savefig_tight_rendered_once(layout):
    ref = io.BytesIO()
    fig = _figure(layout)
    _reference(fig, ref)
    plt.close(fig)

    fig = _figure(layout)
    dpi0 = fig.dpi
    draws = []
    fig_draw = fig.draw
    fig.draw = lambda renderer: (draws.append(renderer), fig_draw(renderer))[1]
    ours = io.BytesIO()
    save_png(fig, ours, dpi=DPI)
    assert len(draws) == 1                      # laid out and measured without a draw, rendered once
    assert fig.dpi == dpi0 and fig.get_layout_engine() is None
    plt.close(fig)

    assert ours.getvalue() == ref.getvalue()
    if layout is None:      # the crop holds what lies past the figure's 770 x 330 pixels: both legends
        w, h = Image.open(ours).size
        assert w > 7.0 * DPI and h > 3.0 * DPI
    assert "Software" not in Image.open(ours).info


def test_save_png_pads_the_tight_box_by_pad_inches():
    sizes = {}
    for pad in (0.0, 0.5):
        fig, ax = plt.subplots(figsize=(4.0, 3.0))
        ax.plot([0.0, 1.0], [0.0, 1.0])
        buf = io.BytesIO()
        save_png(fig, buf, dpi=DPI, pad_inches=pad)
        plt.close(fig)
        sizes[pad] = np.array(Image.open(buf).size)
    np.testing.assert_array_equal(sizes[0.5] - sizes[0.0], [DPI, DPI])     # 0.5 in on each side


@pytest.fixture(scope="module")
def small_study(seed_arm):
    """Coarse and fine meshes, pulses of three of them: every convergence figure."""
    return convergence_study(seed_arm, (2, 4, 6, 20, 24), pulse_elements=(4, 6, 20))


@pytest.fixture(scope="module")
def curves(seed_arm):
    modal = modal_analysis(build_fe_model(seed_arm, 8))
    res = [reduce_model(modal, "modal", measure=False), reduce_model(modal, "balanced", measure=False)]
    return reduction_curves(modal, res, nt=201)


def _reference_save_figure(fig, path):
    _reference(fig, path)
    plt.close(fig)
    return path


def test_plant_and_reduction_figures_are_the_images_of_matplotlibs_tight_box(small_study, curves, tmp_path,
                                                                           monkeypatch):
    ours = (plant_figures.convergence_figures(small_study, tmp_path / "ours")
            + reduction_figures_module.reduction_figures(curves, tmp_path / "ours"))
    monkeypatch.setattr(plant_figures, "save_figure", _reference_save_figure)
    monkeypatch.setattr(reduction_figures_module, "save_figure", _reference_save_figure)
    theirs = (plant_figures.convergence_figures(small_study, tmp_path / "theirs")
              + reduction_figures_module.reduction_figures(curves, tmp_path / "theirs"))
    assert [p.name for p in ours] == [p.name for p in theirs] == [
        "g31_coarse.png", "g31_fine.png", "pulse_convergence.png", "frequency_convergence.png",
        "fig07_single_modes.png", "fig08_six_mode.png", "fig09_k_modes.png", "fig10_pulse.png", "hsv.png"]
    for a, b in zip(ours, theirs):
        assert a.read_bytes() == b.read_bytes(), a.name
