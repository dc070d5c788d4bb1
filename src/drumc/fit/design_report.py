"""What ``drumc design`` prints and writes: a table, JSON, an orchestra stroke, a plot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..physics.stick import DRUM_PRESETS, STICK_PRESETS
from .design import Design

# Digits written to the orchestra: ns for times, 1e-9 rad for the start, 1e-4 m/s² for
# the grip; the re-read stroke's hits move by far less than a microsecond.
TIME_DIGITS, ANGLE_DIGITS, GRIP_DIGITS = 9, 9, 4
POINTS_PER_LINE = 4  # grip steps per line of the written curve
CURVE_BREAK = ", \\\n          "  # a continued line inside the curve


def _g(value: float, digits: int) -> str:
    """A fixed-point number without trailing zeros (``0.03``, ``-60``)."""
    text = f"{value:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def grip_text(d: Design) -> str:
    """The designed grip as an orchestra curve of steps."""
    points = d.steps
    parts = [f"{_g(points[0][0], TIME_DIGITS)}s {_g(points[0][1], GRIP_DIGITS)}"]
    parts += [f"step {_g(t, TIME_DIGITS)}s {_g(g, GRIP_DIGITS)}" for t, g in points[1:]]
    rows = [
        ", ".join(parts[i : i + POINTS_PER_LINE]) for i in range(0, len(parts), POINTS_PER_LINE)
    ]
    return "curve(" + CURVE_BREAK.join(rows) + ")"


def _preset(table: dict, value, what: str) -> str:
    name = next((k for k, v in table.items() if v == value), None)
    if name is None:  # the command line only offers presets
        raise ValueError(f"no preset {what} matches {value!r}")
    return name


def stroke_line(d: Design, name: str) -> str:
    """``stroke NAME …``: the designed stroke in the orchestra language (continued lines)."""
    s = d.spec
    restore = s.restore
    assert restore is not None and restore.after_impacts is not None
    gravity = s.gravity(np.zeros(1))[0]
    fields = [
        f"stroke {name} stick={_preset(STICK_PRESETS, s.stick, 'stick')} "
        f"drum={_preset(DRUM_PRESETS, s.drum, 'drum')} "
        f"theta0={_g(s.theta0, ANGLE_DIGITS)}rad omega0={_g(s.omega0, 6)}rad/s"
        + ("" if gravity == 9.8 else f" gravity={gravity:g}m/s²"),
        f"grip={grip_text(d)}",
        f"restore=restore(target={_g(restore.target, ANGLE_DIGITS)}rad "
        f"duration={_g(restore.duration, TIME_DIGITS)}s after={restore.after_impacts}) "
        f"length={s.length_samples}smp main_hit={s.main_hit}",
    ]
    return " \\\n    ".join(fields)


def orchestra(d: Design, name: str, command: str) -> str:
    """A self-contained orchestra defining the designed stroke ``name``."""
    worst_t, worst_v = d.worst
    return (
        f"; designed by `{command}`\n"
        f"; {len(d.hits)} hits, main hit {d.main_hit}; the engine's hits are within "
        f"{worst_t * 1e3:.4f} ms and {worst_v * 100:.4f} % of the targets\n"
        f"{stroke_line(d, name)}\n"
    )


def _speed(value: float | None) -> str:
    return "free" if value is None else f"{value:.3f}"


def text(d: Design, name: str) -> str:
    """The table of targets against the engine's hits, and the solved parameters."""
    s = d.spec
    lines = [
        f"design '{name}': {len(d.hits)} hits, main hit {d.main_hit}, theta0 "
        f"{s.theta0:.5f} rad, omega0 {s.omega0:g} rad/s, {s.length_samples} samples",
        "  hit  target s  speed rad/s    engine s  speed rad/s   error ms  error %",
    ]
    for i, h in enumerate(d.hits, 1):
        mark = "*" if i == d.main_hit else " "
        lines.append(
            f"  {i:>3}{mark} {h.target.time:8.5f}  {_speed(h.target.speed):>11}  "
            f"{h.time:10.6f}  {h.speed:11.4f}  {h.time_error * 1e3:+9.5f}  "
            f"{h.speed_error * 100:+7.4f}"
        )
    steps = ", ".join(f"{g:.1f} from {t:.4f} s" for t, g in d.steps)
    lines.append(f"  grip (m/s²): {steps}")
    return "\n".join(lines)


def as_json(d: Design, name: str) -> str:
    s = d.spec
    payload = {
        "name": name,
        "main_hit": d.main_hit,
        "theta0_rad": s.theta0,
        "omega0_rad_s": s.omega0,
        "grip": [{"from_s": t, "grip_m_s2": g} for t, g in d.steps],
        "length_samples": s.length_samples,
        "hits": [
            {
                "target_time_s": h.target.time,
                "target_speed_rad_s": h.target.speed,
                "time_s": h.time,
                "speed_rad_s": h.speed,
                "time_error_ms": h.time_error * 1e3,
                "speed_error_pct": h.speed_error * 100,
            }
            for h in d.hits
        ],
    }
    return json.dumps(payload, indent=2)


def plot(d: Design, path: Path, title: str) -> None:
    """The stroke's angle with target and achieved hits, their speeds, and the grip."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = d.result
    t = np.arange(len(r.angles)) / r.rate
    fig, (top, mid, low) = plt.subplots(
        3, 1, figsize=(10, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1.5, 1.2]}
    )
    top.plot(t, r.angles, lw=1, color="0.2", label="designed stroke")
    top.axhline(r.floor, color="0.6", lw=0.8, ls="--", label="drumhead")
    targets = np.array([h.target.time for h in d.hits])
    achieved = np.array([h.time for h in d.hits])
    top.plot(
        targets,
        np.full(len(targets), r.floor),
        "^",
        ms=8,
        color="tab:orange",
        label="target onsets",
    )
    top.plot(
        achieved,
        np.full(len(achieved), r.floor),
        "o",
        ms=5,
        mfc="none",
        color="tab:blue",
        label="achieved impacts",
    )
    top.set_ylabel("angle (rad)")
    top.set_title(title)
    top.legend(loc="upper right", fontsize=8)
    wanted = [(h.target.time, h.target.speed) for h in d.hits if h.target.speed is not None]
    if wanted:
        mid.plot(*zip(*wanted, strict=True), "^", ms=8, color="tab:orange", label="target")
    mid.plot(
        achieved,
        [h.speed for h in d.hits],
        "o",
        ms=5,
        mfc="none",
        color="tab:blue",
        label="achieved",
    )
    mid.set_ylabel("speed (rad/s)")
    mid.legend(loc="upper right", fontsize=8)
    low.plot(t, r.grip, lw=1, color="tab:green", drawstyle="steps-post")
    low.set_ylabel("grip (m/s²)")
    low.set_xlabel("time in the stroke (s)")
    fig.tight_layout()
    fig.savefig(path, format=path.suffix.lstrip(".") or "png", dpi=120)
    plt.close(fig)
