"""Plots in the style of the thesis's Figs. 24-28: the angle with its impacts, the grip below.

A stream's plot has a lane between the two: each note's first-impact speed
(its dynamic, what the MIDI velocity and the audio level follow), so a
crescendo shows as a rising line; where the score is metric (it sets a
tempo, a meter or an origin) the angle panel carries bar lines and numbers.

matplotlib is an optional extra (``pip install 'drumc[plot]'``); it is imported
only when a plot is drawn, and its absence is one clear DrumcError.  Figures
are drawn on the Agg canvas without pyplot, so nothing needs a display and no
global figure state leaks between calls.  The file type follows the suffix:
``.png`` or ``.svg``.
"""

from __future__ import annotations

import gc
import os
from pathlib import Path

import numpy as np

from ..errors import DrumcError, ParameterError
from ..outputs import atomic_path
from ..stream import BLOCK, MotorStream
from . import register

FORMATS = (".png", ".svg")
FIGURE_SIZE = (10.0, 6.0)  # inches
DPI = 120
MAX_POINTS = 4000  # longer curves are drawn as a per-bin min/max envelope
MAX_MARKER_LINES = 120  # note starts are drawn only when this few are in view
MAX_BAR_LINES = 400  # bar lines beyond this many in view would be a grey wash
MAX_BAR_NUMBERS = 32  # bar numbers written at most; every k-th bar past that
MAX_LABELS = 40  # note names are written only when this few markers are in view
LABEL_GAP = 0.012  # fraction of the window between two written note names
INSTALL = "pip install 'drumc[plot]'"


def _matplotlib():
    """The ``matplotlib.figure`` and Agg canvas modules, or a DrumcError saying how to get them."""
    try:
        import matplotlib
        from matplotlib.backends import backend_agg
        from matplotlib.figure import Figure
    except ImportError as error:
        if (error.name or "").partition(".")[0] == "matplotlib":
            raise DrumcError(
                f"plotting needs matplotlib, which is not installed: {INSTALL}"
            ) from None
        # Installed but broken (a dependency missing, or shadowed by a local file):
        # "not installed" would send the user to reinstall what they already have.
        raise DrumcError(f"matplotlib is installed but cannot be imported: {error}") from None
    return matplotlib, Figure, backend_agg.FigureCanvasAgg


def _collections():
    """``matplotlib.collections`` (imported with the figure module by ``_matplotlib``)."""
    _matplotlib()
    from matplotlib import collections

    return collections


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """A curve thinned for drawing: (m,) times and values keeping each bin's min and max."""
    n = len(y)
    if n <= max_points:
        return t, y
    bins = max_points // 2
    return _extremes(t, y, -(-n // bins), bins)


def _extremes(t: np.ndarray, y: np.ndarray, size: int, bins: int):
    """Min and max of each of ``bins`` bins of ``size`` samples, in time order; the last
    bins padded with the last sample."""
    n = len(y)
    pad = bins * size - n
    yy = np.concatenate([y, np.full(pad, y[-1])]).reshape(bins, size)
    tt = np.concatenate([t, np.full(pad, t[-1])]).reshape(bins, size)
    lo, hi = yy.argmin(axis=1), yy.argmax(axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(bins)
    times = np.stack([tt[rows, first], tt[rows, second]], axis=1).reshape(-1)
    values = np.stack([yy[rows, first], yy[rows, second]], axis=1).reshape(-1)
    return times, values


def stream_envelope(stream: MotorStream, grip: bool = False, max_points: int = MAX_POINTS):
    """``envelope(stream.times, angles or grip)``, read block by block: the same points."""
    n = stream.length
    if n <= max_points:
        block = stream.window(0, n)
        y = block.grip if grip else block.angles
        assert y is not None
        return envelope(block.times, y, max_points)
    bins = max_points // 2
    size = -(-n // bins)
    step = size * max(1, BLOCK // size)  # whole bins per block
    times, values = [], []
    for block in stream.blocks(step):
        y = block.grip if grip else block.angles
        assert y is not None
        t, v = _extremes(block.times, y, size, -(-len(y) // size))
        times.append(t)
        values.append(v)
        last = block.times[-1], y[-1]
    # Bins made only of padding (the last sample repeated), as the whole-array envelope has.
    spare = 2 * (bins - -(-n // size))
    times.append(np.full(spare, last[0]))
    values.append(np.full(spare, last[1]))
    return np.concatenate(times), np.concatenate(values)


def check_suffix(path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ParameterError(
            f"plot file must end in {' or '.join(FORMATS)}, got {os.fspath(path)!r}"
        )
    return suffix


def _figure(title: str):
    matplotlib, Figure, Canvas = _matplotlib()
    fig = Figure(figsize=FIGURE_SIZE, dpi=DPI)
    # Fixed margins: a constrained layout costs extra drawing passes for the same result.
    fig.subplots_adjust(left=0.08, right=0.98, top=0.94, bottom=0.08, hspace=0.08)
    Canvas(fig)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    top.set_title(title)
    top.set_ylabel("stick angle (rad)")
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("thumb acceleration (m/s²)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    return fig, top, bottom


def _draw_angle(
    ax,
    t,
    angles,
    impact_times,
    floor: float | None,
    curve=None,
    impact_angles=None,
    impact_heads=None,
) -> None:
    """``curve``: the (times, values) to draw if already thinned (``stream_envelope``);
    ``impact_heads``: each impact's own head angle (a kit arm's drums lie at different
    heights), else the impacts sit on ``floor``; ``impact_angles``: where to mark them
    when there is no floor."""
    ax.plot(*(curve or envelope(t, angles)), color="tab:blue", linewidth=0.9, label="angle")
    if floor is not None and not np.isfinite(floor):
        floor = None  # no head to draw: the impacts sit where the stream has them
    heads = [floor] if floor is not None else []
    if floor is not None and impact_heads is not None and len(impact_heads):
        heads = sorted({float(floor), *np.unique(impact_heads).tolist()})
    for k, head in enumerate(heads):
        label = ("drumheads" if len(heads) > 1 else "drumhead") if k == 0 else None
        ax.axhline(head, color="0.4", linestyle="--", linewidth=0.8, label=label)
    if len(impact_times):
        if floor is not None:
            y = floor if impact_heads is None else impact_heads
        elif impact_angles is not None:
            y = impact_angles
        else:
            y = np.interp(impact_times, t, angles)
        ax.plot(
            impact_times,
            np.broadcast_to(y, np.shape(impact_times)),
            "v",
            color="tab:red",
            markersize=4,
            label=f"impacts ({len(impact_times)})",
        )
    ax.legend(loc="upper right", fontsize="small")


def _draw_grip(ax, t, grip) -> None:
    ax.plot(*envelope(t, grip), color="tab:green", linewidth=0.9)


def _stream_figure(title: str, with_grip: bool):
    """Angle above, the first-impact lane, and the grip below (if there is one)."""
    matplotlib, Figure, Canvas = _matplotlib()
    fig = Figure(figsize=FIGURE_SIZE, dpi=DPI)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.92, bottom=0.08, hspace=0.1)
    Canvas(fig)
    ratios = (3, 1.3, 1) if with_grip else (3, 1.3)
    axes = fig.subplots(len(ratios), 1, sharex=True, height_ratios=ratios)
    axes[0].set_title(title, pad=14)
    axes[0].set_ylabel("stick angle (rad)")
    axes[1].set_ylabel("first impact\n(rad/s)")
    if with_grip:
        axes[2].set_ylabel("grip (m/s²)")
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def first_impacts(stream: MotorStream, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """(k,) times and speeds of each note's first impact within ``t0``..``t1`` s."""
    onsets = stream.onsets  # read as columns: no Onset object per impact
    first = np.unique(onsets.notes, return_index=True)[1]
    times, speeds = onsets.times[first], onsets.speeds[first]
    inside = (t0 <= times) & (times <= t1)
    times, speeds = times[inside], speeds[inside]
    order = np.lexsort((speeds, times))
    return times[order], speeds[order]


def _draw_dynamics(ax, times: np.ndarray, speeds: np.ndarray) -> None:
    if len(times):
        ax.vlines(times, 0, speeds, color="tab:red", linewidth=0.6, alpha=0.5)
        ax.plot(times, speeds, "o-", color="tab:red", markersize=2.5, linewidth=0.8)
        ax.set_ylim(0, 1.1 * float(speeds.max()))


def is_metric(tempo_map) -> bool:
    """Whether a score's time is bars and beats: it set a tempo, a meter or an origin."""
    if tempo_map is None:
        return False
    default = len(tempo_map.meters) == 1 and tempo_map.meters[0][0].bar_beats == 4.0
    return bool(tempo_map.points) or not default or tempo_map.origin > 0


def bar_starts(tempo_map, t0: float, t1: float) -> list[tuple[int, float]]:
    """(bar number, start s) of the bars that start within ``t0``..``t1`` s."""
    bars: list[tuple[int, float]] = []
    first = max(1, tempo_map.beats_to_bar_beat(max(float(tempo_map.beats(t0)), 0.0))[0])
    bar = first
    while len(bars) <= MAX_BAR_LINES:
        start = float(tempo_map.seconds(tempo_map.meter_at_bar(bar)[1]))
        if start > t1:
            break
        if start >= t0:
            bars.append((bar, start))
        bar += 1
    return bars


def _draw_bars(axes, tempo_map, t0: float, t1: float) -> None:
    bars = bar_starts(tempo_map, t0, t1)
    if not bars or len(bars) > MAX_BAR_LINES:
        return
    step = -(-len(bars) // MAX_BAR_NUMBERS)
    LineCollection = _collections().LineCollection
    for ax in axes:
        # One collection of full-height lines per panel (x in data, y in axes
        # units), not an axvline per bar: a hundred Line2D artists cost a fifth
        # of the plot's drawing.  Kept out of the data limits, as axvline is.
        lines = LineCollection(
            [[(start, 0.0), (start, 1.0)] for _, start in bars],
            colors="0.25",
            linewidths=0.6,
            alpha=0.45,
            transform=ax.get_xaxis_transform(),
            zorder=2,
        )
        ax.add_collection(lines, autolim=False)
    for bar, start in bars:
        if (bar - bars[0][0]) % step == 0:
            axes[0].annotate(
                str(bar),
                (start, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize="x-small",
            )


def save_figure(fig, path) -> Path:
    """Write ``fig`` to ``path`` (.png or .svg) atomically, without time stamps in the file."""
    suffix = check_suffix(path)
    matplotlib = _matplotlib()[0]
    metadata = {"Date": None} if suffix == ".svg" else {}
    with matplotlib.rc_context({"svg.hashsalt": "drumc"}), atomic_path(path) as tmp:
        fig.savefig(tmp, format=suffix[1:], metadata=metadata)
    return Path(path)


def plot_stroke(result, path, title: str = "stroke") -> Path:
    """Angle (with impacts on the drumhead line) and grip a_ext(t) of one StrokeResult."""
    check_suffix(path)
    fig, top, bottom = _figure(title)
    t = np.arange(len(result.angles)) / result.rate
    _draw_angle(top, t, result.angles, result.impact_times, result.floor)
    _draw_grip(bottom, t, result.grip)
    return save_figure(fig, path)


def _window(stream: MotorStream, start: float | None, end: float | None) -> slice:
    lo = 0 if start is None else max(0, int(np.floor(start * stream.rate)))
    hi = (
        len(stream.angles)
        if end is None
        else min(len(stream.angles), int(np.ceil(end * stream.rate)) + 1)
    )
    if hi - lo < 2:
        raise ParameterError(
            f"plot window {0 if start is None else start:g}.."
            f"{stream.duration if end is None else end:g} s holds no samples of the "
            f"{stream.duration:g} s stream"
        )
    return slice(lo, hi)


def _draw_markers(ax, stream: MotorStream, t0: float, t1: float) -> None:
    marks = [m for m in stream.markers if t0 <= m.time <= t1 and m.kind != "rest"]
    if len(marks) > MAX_MARKER_LINES:  # a whole long piece: lines would fill the plot
        return
    for m in marks:
        ax.axvline(m.time, color="0.6", linestyle=":", linewidth=0.7)
    if len(marks) > MAX_LABELS:
        return
    last = -np.inf
    for m in marks:
        # Labels closer than LABEL_GAP of the window would print over each other.
        if m.time - last >= LABEL_GAP * (t1 - t0):
            ax.annotate(
                m.label,
                (m.time, 1.0),
                xycoords=("data", "axes fraction"),
                rotation=90,
                va="top",
                ha="right",
                fontsize="x-small",
                color="0.35",
            )
            last = m.time


def plot_stream(
    stream: MotorStream,
    path,
    *,
    grip: np.ndarray | None = None,
    start: float | None = None,
    end: float | None = None,
    floor: float | None = None,
    title: str | None = None,
) -> Path:
    """A stream (or its window ``start``..``end`` s): angle, impacts, note starts and bar
    lines; below, each note's first-impact speed, then the grip (n,) m/s² if given."""
    check_suffix(path)
    return save_figure(stream_figure(stream, grip, start, end, floor, title), path)


def stream_figure(
    stream: MotorStream,
    grip: np.ndarray | None = None,
    start: float | None = None,
    end: float | None = None,
    floor: float | None = None,
    title: str | None = None,
):
    """The figure ``plot_stream`` saves (its axes: angle, first impacts[, grip])."""
    window = _window(stream, start, end)
    t = stream.times[window]
    onsets = stream.onsets
    inside = (onsets.times >= t[0]) & (onsets.times <= t[-1])
    times = onsets.times[inside]
    heads = onsets.heads(floor)[inside] if floor is not None and np.isfinite(floor) else None
    fig, axes = _stream_figure(title or stream.name, with_grip=grip is not None)
    _draw_angle(axes[0], t, stream.angles[window], times, floor, impact_heads=heads)
    _draw_markers(axes[0], stream, t[0], t[-1])
    _draw_dynamics(axes[1], *first_impacts(stream, t[0], t[-1]))
    if grip is not None:
        _draw_grip(axes[2], t, grip[window])
    if is_metric(stream.tempo_map):
        _draw_bars(axes, stream.tempo_map, t[0], t[-1])
    axes[0].set_xlim(t[0], t[-1])
    return fig


def plot_whole(stream: MotorStream, path, title: str | None = None) -> Path:
    """The whole stream as ``plot_stream(stream, path, grip=stream.grip, floor=stream.head)``
    draws it, read block by block (the curves are thinned to MAX_POINTS anyway)."""
    check_suffix(path)
    if stream.length < 2:
        _window(stream, None, None)  # the same error as plot_stream
    has_grip = stream.window(0, 1).grip is not None
    last = (stream.length - 1) / stream.rate
    fig, axes = _stream_figure(title or stream.name, with_grip=has_grip)
    times = stream.onsets.times
    # Without a finite head (a hand-built stream) impacts are marked on the curve,
    # interpolated between the samples around them.
    i = np.clip(np.floor(times * stream.rate).astype(np.int64), 0, stream.length - 2)
    a, b = stream.samples.take(i), stream.samples.take(i + 1)
    y = a + (b - a) * np.clip(times * stream.rate - i, 0.0, 1.0)
    curve = stream_envelope(stream)
    heads = stream.onsets.heads(stream.head) if np.isfinite(stream.head) else None
    _draw_angle(
        axes[0], None, None, times, stream.head, curve=curve, impact_angles=y, impact_heads=heads
    )
    _draw_markers(axes[0], stream, 0.0, last)
    _draw_dynamics(axes[1], *first_impacts(stream, 0.0, last))
    if has_grip:
        axes[2].plot(*stream_envelope(stream, grip=True), color="tab:green", linewidth=0.9)
    if is_metric(stream.tempo_map):
        _draw_bars(axes, stream.tempo_map, 0.0, last)
    axes[0].set_xlim(0.0, last)
    return save_figure(fig, path)


@register("plot", ".png", "plot of the angle with impacts and note starts (PNG)", extra="plot")
def write(stream: MotorStream, path, options: dict) -> None:
    arm = options.get("arm")  # a kit's arm: its plot says which (drumc.render.arms)
    plot_whole(stream, path, title=f"{stream.name}, arm {arm}" if arm else None)
    # A figure, its canvas and its axes reference each other: without a collection
    # here their ~25 MB (the Agg pixel buffer among them) would wait for Python's
    # next full collection, under the outputs written after the plot.
    gc.collect()
