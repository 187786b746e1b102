"""The arm's motion as a picture: a filmstrip of the deformed arm on the full nonlinear plant and
an animated GIF of the whole maneuver (self-contained: embedded in the page, no script).

The nonlinear verification keeps the plant's node positions at a few hundred samples of the run
(:class:`~flexctl.verification.harness.VerificationResult` ``nodes``); the pictures are drawn
from those, the verified run itself.

Each link's bending (its nodes' distance from the chord between its ends) is drawn multiplied
by an exaggeration factor (stated on every picture), so the joints and the tip stay where they
are; the rigid arm at the reference angles is drawn in grey behind it.
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ._mpl import figure, to_png

if TYPE_CHECKING:
    from ..spec import DesignSpec
    from ..verification.harness import VerificationResult

__all__ = ["ArmMotion", "arm_motion", "plot_filmstrip", "animate_motion", "gif_bytes", "scale_text",
           "FILMSTRIP_FRAMES", "ANIMATION_FRAMES"]

FILMSTRIP_FRAMES = 10
ANIMATION_FRAMES = 60


@dataclass(frozen=True, eq=False)
class ArmMotion:
    """Node positions of the nonlinear plant at chosen samples.

    Attributes
    ----------
    t : ndarray, shape (F,)
        Sample instants (s).
    sample : ndarray of int, shape (F,)
        Their indices in the run.
    nodes : ndarray, shape (F, 2, N, 2)
        Node positions (m) with each link's bending (its nodes' distance from the link's chord)
        multiplied by ``exaggeration``.
    rigid : ndarray, shape (F, 2, N, 2)
        Node positions (m) of the straight arm at the reference joint angles.
    tip_trace : ndarray, shape (K, 2)
        True tip position (m) at every sample (not exaggerated).
    exaggeration : float
        Factor on the elastic displacements in ``nodes``.
    filmstrip : ndarray of int
        Indices into ``t`` of the filmstrip's instants.
    max_deflection_m : float
        Largest distance of a node from its link's chord over the frames (m, not exaggerated).
    """

    t: np.ndarray
    sample: np.ndarray
    nodes: np.ndarray
    rigid: np.ndarray
    tip_trace: np.ndarray
    exaggeration: float
    filmstrip: np.ndarray
    max_deflection_m: float


def _nice_factor(x: float) -> float:
    """The largest 1, 2 or 5 times a power of ten not above ``x`` (at least 1)."""
    if not math.isfinite(x) or x <= 1.0:
        return 1.0
    e = math.floor(math.log10(x))
    for m in (5.0, 2.0, 1.0):
        if m * 10 ** e <= x:
            return m * 10 ** e
    return 10 ** e


def _frames(t: np.ndarray, n: int, t_end_motion: float | None = None) -> np.ndarray:
    """Indices into ``t`` of ``n`` instants spread over the motion and the first part of the hold
    (the whole of ``t`` when ``t_end_motion`` is None): for each, the nearest instant of ``t``."""
    t_last = min(float(t[-1]), 1.4 * t_end_motion) if t_end_motion else float(t[-1])
    targets = np.linspace(float(t[0]), t_last, n)
    return np.unique(np.abs(t[None, :] - targets[:, None]).argmin(axis=1))


def _chord_split(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each link's nodes (..., 2, N, 2) as the point on its chord (the line from its first to its
    last node) plus the deviation across the chord: the elastic bending, whatever the plant's
    coordinates.  Exaggerating the deviation keeps the joints and the tip where they are."""
    a, b = nodes[..., :1, :], nodes[..., -1:, :]
    c = b - a
    u = c / np.maximum(np.linalg.norm(c, axis=-1, keepdims=True), 1e-300)
    along = np.sum((nodes - a) * u, axis=-1, keepdims=True)
    on = a + along * u
    return on, nodes - on


def arm_motion(spec: DesignSpec, result: VerificationResult, n_frames: int = ANIMATION_FRAMES) -> ArmMotion:
    """The pictures' frames of the nonlinear run ``result`` (a VerificationResult on ``nonlinear``
    with its node snapshots)."""
    if result.nodes is None or len(result.node_sample) < 2:
        raise ValueError("the nonlinear run kept fewer than two node snapshots")
    t = np.asarray(result.t, float)[result.node_sample]
    anim = _frames(t, n_frames)
    strip = _frames(t, FILMSTRIP_FRAMES, float(spec.maneuver.duration))
    keep = np.union1d(anim, strip)
    true = np.asarray(result.nodes, float)[keep]
    base, dev = _chord_split(true)
    wmax = float(np.max(np.linalg.norm(dev, axis=-1))) if dev.size else 0.0
    length = spec.arm.link1.length + spec.arm.link2.length
    factor = _nice_factor(0.06 * length / wmax) if wmax > 0 else 1.0
    pos = {k: i for i, k in enumerate(keep)}
    return ArmMotion(t=t[keep], sample=np.asarray(result.node_sample)[keep], nodes=base + factor * dev,
                     rigid=np.asarray(result.nodes_rigid, float)[keep], tip_trace=np.asarray(result.tip_xy, float),
                     exaggeration=factor, filmstrip=np.array([pos[k] for k in strip]), max_deflection_m=wmax)


def scale_text(factor: float) -> str:
    """How the bending is drawn: "bending at true scale" or "bending x 20"."""
    return "bending at true scale" if factor == 1 else f"bending x {factor:g}"


def _limits(m: ArmMotion) -> tuple[tuple[float, float], tuple[float, float]]:
    pts = np.concatenate([m.nodes.reshape(-1, 2), m.rigid.reshape(-1, 2), [[0.0, 0.0]]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.06 * float(np.max(hi - lo))
    return (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)


def _draw(ax, m: ArmMotion, i: int, *, trace_to: int | None = None, small: bool = False) -> dict[str, list]:
    """Draw frame ``i`` of ``m`` on ``ax`` (limits fixed by :func:`_limits`, equal aspect): the
    rigid arm, the tip path up to sample ``trace_to`` (when given), both links, the base and the
    elbow.  Returns those artists by name, for :func:`_show_frame`."""
    arts = {"rigid": [ax.plot(m.rigid[i, link, :, 0], m.rigid[i, link, :, 1], color="0.75",
                              lw=3.0 if not small else 2.2, solid_capstyle="round", zorder=1)[0] for link in range(2)]}
    if trace_to is not None:
        arts["trace"] = ax.plot(m.tip_trace[:trace_to + 1, 0], m.tip_trace[:trace_to + 1, 1], color="C1", lw=0.8,
                                zorder=2, label="tip path so far (true scale)")
    arts["links"] = [ax.plot(m.nodes[i, link, :, 0], m.nodes[i, link, :, 1], color=color,
                             lw=1.8 if not small else 1.4, zorder=3)[0] for link, color in ((0, "C0"), (1, "C3"))]
    arts["base"] = ax.plot([0.0], [0.0], "ks", ms=4 if small else 6, zorder=4)
    arts["elbow"] = ax.plot([m.nodes[i, 1, 0, 0]], [m.nodes[i, 1, 0, 1]], "ko", ms=3 if small else 5, zorder=4)
    xl, yl = _limits(m)
    ax.set_xlim(*xl)
    ax.set_ylim(*yl)
    ax.set_aspect("equal")
    return arts


def _show_frame(arts: dict[str, list], m: ArmMotion, i: int, trace_to: int | None = None) -> None:
    """Move the artists of :func:`_draw` to frame ``i``: the data :func:`_draw` plots for it."""
    for link, line in enumerate(arts["rigid"]):
        line.set_data(m.rigid[i, link, :, 0], m.rigid[i, link, :, 1])
    if trace_to is not None:
        arts["trace"][0].set_data(m.tip_trace[:trace_to + 1, 0], m.tip_trace[:trace_to + 1, 1])
    for link, line in enumerate(arts["links"]):
        line.set_data(m.nodes[i, link, :, 0], m.nodes[i, link, :, 1])
    arts["elbow"][0].set_data([m.nodes[i, 1, 0, 0]], [m.nodes[i, 1, 0, 1]])


def plot_filmstrip(m: ArmMotion) -> bytes:
    """The deformed arm at about ten instants (grey: the rigid arm at the reference angles)."""
    idx = list(m.filmstrip)
    cols = 5
    rows = int(math.ceil(len(idx) / cols))
    xl, yl = _limits(m)
    aspect = (yl[1] - yl[0]) / max(xl[1] - xl[0], 1e-9)
    with figure(rows, cols, width=10.0, height=0.6 + rows * 2.0 * min(max(aspect, 0.5), 1.6)) as (fig, axes):
        axes = np.atleast_1d(axes).ravel()
        for a, i in zip(axes, idx):
            _draw(a, m, i, small=True)
            a.set_title(f"t = {m.t[i]:.2f} s", fontsize=8)
            a.tick_params(labelsize=6)
        for a in axes[len(idx):]:
            a.set_visible(False)
        fig.suptitle(f"Deformed arm on the full nonlinear plant: {scale_text(m.exaggeration)} (largest "
                     f"{1e3 * m.max_deflection_m:.3g} mm); grey: rigid arm at the reference angles; axes in m",
                     fontsize=9)
        return to_png(fig)


def _frame_title(m: ArmMotion, i: int) -> str:
    return f"t = {m.t[i]:.2f} s   {scale_text(m.exaggeration)}"


#: colours of a GIF's palette taken exactly: the most frequent ones (background, grid, lines)
GIF_EXACT_COLOURS = 16


def gif_bytes(frames: Sequence[np.ndarray], fps: int) -> bytes:
    """A looping GIF of RGB frames ``(H, W, 3)`` uint8 on one shared palette of at most 256 colours.

    The palette holds the :data:`GIF_EXACT_COLOURS` most frequent colours of the last frame
    exactly (in an animation of a motion, the frame with every colour drawn: the whole tip path)
    and the median cut of every other colour that occurs in any frame, each colour counted once,
    so a rare anti-aliased blend weighs as much as a large area.  Every pixel is mapped to its
    nearest palette colour (Euclidean in RGB, no dithering) through a lookup of each colour that
    occurs.  Frames with at most 256 colours in all are stored exactly.
    """
    from PIL import Image

    def packed(f: np.ndarray) -> np.ndarray:
        return (f[..., 0].astype(np.int32) << 16) | (f[..., 1].astype(np.int32) << 8) | f[..., 2]

    def rgb(k: np.ndarray) -> np.ndarray:
        return np.stack([(k >> 16) & 255, (k >> 8) & 255, k & 255], axis=-1)

    keys = [packed(f) for f in frames]
    present = np.zeros(1 << 24, bool)
    for k in keys:
        present[k] = True
    colours = np.flatnonzero(present)
    if colours.size <= 256:
        pal = rgb(colours)
    else:
        last, count = np.unique(keys[-1], return_counts=True)
        exact = last[np.argsort(-count, kind="stable")[:GIF_EXACT_COLOURS]]
        rest = rgb(np.setdiff1d(colours, exact)).astype(np.uint8)[None]
        cut = Image.fromarray(rest).quantize(colors=256 - exact.size, method=Image.Quantize.MEDIANCUT,
                                             dither=Image.Dither.NONE)
        pal = np.concatenate([rgb(exact), np.asarray(cut.getpalette(), np.int32).reshape(-1, 3)[:256 - exact.size]])
    c = rgb(colours)
    lut = np.zeros(1 << 24, np.uint8)
    lut[colours] = np.sum((c[:, None, :] - pal[None, :, :]) ** 2, axis=-1).argmin(axis=1)
    images = []
    for k in keys:
        im = Image.frombytes("P", (k.shape[1], k.shape[0]), lut[k].tobytes())
        im.putpalette(pal.astype(np.uint8).tobytes())
        images.append(im)
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return buf.getvalue()


def animate_motion(m: ArmMotion, fps: int = 10, dpi: int = 72) -> bytes:
    """Animated GIF of the whole maneuver (loops; deterministic bytes for the same motion).

    One figure is drawn and laid out once (the limits are fixed by :func:`_limits`); its static
    part (axes, grid, ticks, labels) is rendered once.  Each frame restores that image, moves the
    arm's artists (:func:`_show_frame`) and sets the title, and draws them over it in matplotlib's
    order (z-order, then order of creation).  The frames go to :func:`gif_bytes`.
    """
    frames = []
    with figure(width=5.6, height=4.2) as (fig, ax):
        arts = _draw(ax, m, 0, trace_to=int(m.sample[0]))
        title = ax.set_title(_frame_title(m, 0), fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        fig.tight_layout()          # at the report's dpi, as every figure; then rendered at ``dpi``
        fig.set_dpi(dpi)
        moving = sorted([a for group in arts.values() for a in group] + [title], key=lambda a: a.get_zorder())
        for a in moving:
            a.set_animated(True)
        canvas = fig.canvas
        canvas.draw()
        static = canvas.copy_from_bbox(fig.bbox)
        for i in range(m.t.size):
            _show_frame(arts, m, i, trace_to=int(m.sample[i]))
            title.set_text(_frame_title(m, i))
            canvas.restore_region(static)
            for a in moving:
                ax.draw_artist(a)
            frames.append(np.array(canvas.buffer_rgba())[..., :3])
    return gif_bytes(frames, fps)
