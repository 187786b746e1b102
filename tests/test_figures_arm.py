"""The arm's pictures and the report's PNG writer: the animated GIF shows every frame of the motion,
the same bytes on every call, each frame the picture a full draw of that frame gives; the GIF writer
stores frames of at most 256 colours exactly and maps every other pixel to its nearest palette
colour; to_png gives the image matplotlib's own tight bounding box gives."""
import io

import numpy as np
import pytest
from PIL import Image, ImageSequence

from flexctl.report._mpl import PAD_INCHES, STYLE, figure, legend_outside, plt, to_png
from flexctl.report.figures_arm import ArmMotion, _draw, _frame_title, animate_motion, gif_bytes, plot_filmstrip


def _motion(frames: int = 9, samples: int = 120, nodes: int = 6) -> ArmMotion:
    """A two-link arm swinging link 1 through 90 degrees with link 2 folding, link 2 bent by a
    half sine across its chord (the frames at evenly spread samples of a ``samples``-long run)."""
    sample = np.linspace(0, samples - 1, frames).round().astype(int)
    t = sample * 0.01
    s = np.linspace(0.0, 1.0, nodes)
    q1 = 0.5 * np.pi * sample / (samples - 1)
    q2 = 0.6 * np.sin(np.pi * sample / (samples - 1))
    rigid = np.zeros((frames, 2, nodes, 2))
    nodes_xy = np.zeros_like(rigid)
    for f in range(frames):
        e1 = np.array([np.cos(q1[f]), np.sin(q1[f])])
        e2 = np.array([np.cos(q1[f] + q2[f]), np.sin(q1[f] + q2[f])])
        n2 = np.array([-e2[1], e2[0]])
        rigid[f, 0] = 0.5 * s[:, None] * e1
        rigid[f, 1] = 0.5 * e1 + 0.4 * s[:, None] * e2
        nodes_xy[f] = rigid[f]
        nodes_xy[f, 1] += 0.03 * np.sin(np.pi * s)[:, None] * n2 * np.sin(3.0 * t[f])
    k = np.arange(samples)
    a1, a12 = 0.5 * np.pi * k / (samples - 1), 0.5 * np.pi * k / (samples - 1) + 0.6 * np.sin(np.pi * k / (samples - 1))
    tip = np.stack([0.5 * np.cos(a1) + 0.4 * np.cos(a12), 0.5 * np.sin(a1) + 0.4 * np.sin(a12)], axis=1)
    return ArmMotion(t=t, sample=sample, nodes=nodes_xy, rigid=rigid, tip_trace=tip, exaggeration=1.0,
                     filmstrip=np.arange(frames), max_deflection_m=0.03)


def _frames(gif: bytes) -> list[np.ndarray]:
    return [np.asarray(f.convert("RGB"), int) for f in ImageSequence.Iterator(Image.open(io.BytesIO(gif)))]


def _full_render(m: ArmMotion, i: int, dpi: int = 72) -> np.ndarray:
    """Frame ``i`` drawn the straightforward way: a fresh figure, every artist, laid out, saved."""
    with figure(width=5.6, height=4.2) as (fig, ax):
        _draw(ax, m, i, trace_to=int(m.sample[i]))
        ax.set_title(_frame_title(m, i), fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        with plt.rc_context(STYLE):
            fig.tight_layout()
            buf = io.BytesIO()
            fig.savefig(buf, format="rgba", dpi=dpi)
        w, h = fig.get_size_inches()
        return np.frombuffer(buf.getvalue(), np.uint8).reshape(int(h * dpi), int(w * dpi), 4)[..., :3].astype(int)


def test_animation_has_every_frame_deterministic_and_each_is_the_full_draw_of_that_frame():
    m = _motion()
    gif = animate_motion(m)
    assert gif[:6] == b"GIF89a" and animate_motion(m) == gif
    frames = _frames(gif)
    assert len(frames) == m.t.size
    im = Image.open(io.BytesIO(gif))
    assert im.info["loop"] == 0 and im.info["duration"] == 100          # 10 frames per second, looping
    for i in (0, m.t.size // 2, m.t.size - 1):
        ref = _full_render(m, i)
        assert frames[i].shape == ref.shape == (302, 403, 3)
        d = np.abs(frames[i] - ref).max(axis=-1)
        # the palette rounds a few anti-aliased shades; the blitted artists lie over the grid lines
        assert d.mean() < 0.2 and np.sum(d > 32) <= 20, (i, d.mean(), np.sum(d > 32))
    # the picture moves: the arm is elsewhere in the last frame, the orange tip path has grown
    assert np.mean(np.abs(frames[0] - frames[-1]).max(axis=-1) > 32) > 1e-3
    orange = [np.sum((f[..., 0] > 200) & (f[..., 1] > 100) & (f[..., 1] < 170) & (f[..., 2] < 80)) for f in frames]
    assert orange[-1] > orange[0] + 50


def test_gif_writer_stores_up_to_256_colours_exactly():
    black, red, grey = (0, 0, 0), (200, 30, 30), (128, 128, 128)
    last = np.full((8, 10, 3), 255, np.uint8)
    last[2:4, :] = black
    last[5, 3:7] = red
    last[7, 0] = grey
    first = np.full_like(last, 255)
    first[:, 4] = red
    first[0, 0] = (250, 250, 250)       # a colour of the first frame only
    gif = gif_bytes([first, last], fps=5)
    a, b = _frames(gif)
    np.testing.assert_array_equal(a, first)
    np.testing.assert_array_equal(b, last)
    assert Image.open(io.BytesIO(gif)).info["duration"] == 200
    assert gif_bytes([first, last], fps=5) == gif


def test_gif_writer_maps_every_pixel_to_its_nearest_palette_colour():
    """More than 256 colours: the frequent ones (background, lines) stay exact, every pixel goes to
    the nearest colour of the palette (no colour the GIF holds is nearer to it), rare shades too."""
    rng = np.random.default_rng(3)
    last = np.full((40, 40, 3), 255, np.uint8)
    last[:10, :10] = (0, 0, 0)
    last[12:16, :] = (31, 119, 180)
    last[20:22, :] = (214, 39, 40)
    last[25:27, :] = (191, 191, 191)
    shades = rng.integers(0, 256, size=(400, 3)).astype(np.uint8)      # 400 rare colours, one pixel each
    last[30:] = shades.reshape(10, 40, 3)
    first = np.full_like(last, 255)
    first[30:, :] = (128, 128, 128)
    first[5, :20] = (252, 253, 251)         # near-white, in neither frame's frequent colours
    frames = [first, last]
    decoded = _frames(gif_bytes(frames, fps=10))
    held = np.unique(np.concatenate([d.reshape(-1, 3) for d in decoded]), axis=0)
    assert len(held) <= 256
    for f, d in zip(frames, decoded):
        src = f.reshape(-1, 3).astype(int)
        got = d.reshape(-1, 3)
        best = ((src[:, None, :] - held[None, :, :]) ** 2).sum(-1).min(axis=1)
        np.testing.assert_array_equal(((got - src) ** 2).sum(-1), best)
    np.testing.assert_array_equal(decoded[1][:27], last[:27].astype(int))      # the frequent colours exactly
    np.testing.assert_array_equal(decoded[0][5, :20], np.full((20, 3), 255))   # near-white is white


@pytest.mark.parametrize("where", ["right", "bottom"])
def test_to_png_is_the_image_of_matplotlibs_tight_bounding_box(where):
    """One layout and one draw give the image (size and pixels) that ``tight_layout`` followed by
    ``savefig(bbox_inches="tight")`` gives, the legend outside the axes (beside them, or under the
    whole figure, past its edge) inside the image."""
    def draw():
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.0, 4.0), sharex=True)
        x = np.linspace(0.0, 2.0, 400)
        ax.plot(x, np.sin(5 * x), label="a long legend entry for the first curve")
        ax.plot(x, np.cos(3 * x), label="second")
        ax2.semilogy(x, 1 + x ** 3)
        ax.set_title("title")
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("value (1)")
        legend_outside(ax, where=where, ncol=2)
        return fig

    with plt.rc_context(STYLE):
        fig = draw()
        png = to_png(fig)
        plt.close(fig)
        fig = draw()
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", metadata={"Software": None}, bbox_inches="tight", pad_inches=PAD_INCHES)
        plt.close(fig)
    ours, theirs = Image.open(io.BytesIO(png)), Image.open(io.BytesIO(buf.getvalue()))
    assert ours.size == theirs.size
    if where == "bottom":                      # the legend under the figure makes the image taller than it
        assert ours.size[1] > 4.0 * STYLE["figure.dpi"]
    np.testing.assert_array_equal(np.asarray(ours.convert("RGB")), np.asarray(theirs.convert("RGB")))


def test_filmstrip_is_a_deterministic_png():
    m = _motion()
    a = plot_filmstrip(m)
    assert a[:8] == b"\x89PNG\r\n\x1a\n" and plot_filmstrip(m) == a
