"""What ``drumc preview -o DIR`` writes: the tracked run as CSV, and a plot of it.

``NAME.tracked.csv`` has one row per loop tick; ``NAME.preview.png`` draws
the written and the tracked angle with each note's first impact marked as
struck or missed, and the tracking error with the saturated ticks below.
The plot needs matplotlib (the ``plot`` extra); without it only the CSV is
written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .run import Preview

CSV_COLUMNS = (
    "time_s",
    "written_rad",
    "reference_rad",
    "tracked_rad",
    "error_rad",
    "velocity_rad_s",
    "torque_nm",
    "feedforward_nm",
    "saturated",
    "kp",
    "ki",
    "kd",
)
CSV_FORMATS = ("%.6f", "%.9f", "%.9f", "%.9f", "%.9f", "%.6f", "%.6f", "%.6f", "%d",
               "%.6g", "%.6g", "%.6g")  # fmt: skip
PLOT_INSTALL = "pip install 'drumc[plot]'"


def write_tracked_csv(result: Preview, path: str | Path) -> None:
    """``CSV_COLUMNS``, one row per simulated tick (fewer than the stream if it diverged)."""
    trace = result.trace
    n = len(trace.angle)
    repeat = max(1, round(trace.rate / result.stream.rate))
    gains = np.repeat(result.schedule, repeat, axis=0)[:n]
    ff = result.feedforward[:n] if result.feedforward is not None else np.zeros(n)
    columns = [
        np.arange(n) / trace.rate,
        result.written[:n],
        result.reference[:n],
        trace.angle,
        result.written[:n] - trace.angle,
        trace.velocity,
        trace.torque,
        ff,
        trace.saturated.astype(int),
        gains[:, 0],
        gains[:, 1],
        gains[:, 2],
    ]
    with open(path, "w", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join(CSV_COLUMNS) + "\n")
        np.savetxt(handle, np.column_stack(columns), fmt=list(CSV_FORMATS), delimiter=",")


def have_matplotlib() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def write_plot(result: Preview, path: str | Path) -> None:
    """Angle (written vs tracked, hits and misses) over the tracking error and saturation."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..render.plot import envelope

    trace, stream = result.trace, result.stream
    t = np.arange(len(trace.angle)) / trace.rate
    figure = Figure(figsize=(12.0, 6.5), dpi=120)
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    top.plot(*envelope(t, result.written[: len(t)]), lw=1.6, color="0.75", label="written")
    top.plot(*envelope(t, trace.angle), lw=0.6, color="tab:blue", label="tracked")
    if np.isfinite(stream.head):
        top.axhline(stream.head, color="0.3", lw=0.5, ls=":")
    _mark_notes(top, result)
    top.set_ylabel("angle (rad)")
    top.legend(loc="upper right", fontsize=8, ncol=4)
    top.set_title(_title(result), fontsize=10)
    error = result.written[: len(t)] - trace.angle
    bottom.plot(*envelope(t, error), lw=0.6, color="tab:purple")
    sat = trace.saturated
    if sat.any():
        low, high = float(np.min(error)), float(np.max(error))
        bottom.fill_between(t, low, high, where=sat, color="tab:red", alpha=0.25, lw=0,
                            label="torque saturated")  # fmt: skip
        bottom.legend(loc="upper right", fontsize=8)
    bottom.set_ylabel("error (rad)")
    bottom.set_xlabel("time (s)")
    figure.tight_layout()
    figure.savefig(path, format=Path(path).suffix.lstrip(".") or "png")


def _mark_notes(axes, result: Preview) -> None:
    head = result.stream.head if np.isfinite(result.stream.head) else 0.0
    hits = [n for n in result.notes if n.hit]
    misses = [n for n in result.notes if n.hit is False]
    if hits:
        axes.plot([n.tracked_s for n in hits], [head] * len(hits), "v", ms=4,
                  color="tab:green", label=f"struck ({len(hits)})")  # fmt: skip
    if misses:
        axes.plot([n.commanded_s for n in misses], [head] * len(misses), "x", ms=8, mew=2,
                  color="tab:red", label=f"missed ({len(misses)})")  # fmt: skip


def _title(result: Preview) -> str:
    s = result.summary
    parts = [
        f"{result.stream.name}: tracked on plant {s['plant']}",
        "feedforward" if s["feedforward"] else "no feedforward",
        f"gains {Path(s['gains']).name}" if s["gains"] != "plant" else "plant gains",
    ]
    if s["lead"]:
        parts.append("lead-compensated")
    if s["diverged"]:
        parts.append(f"UNSTABLE: diverged at {s['unstable_at_s']:.3f} s")
    elif s["unstable"]:
        parts.append("UNSTABLE gains (bounded only by the torque limit)")
    return ", ".join(parts)
