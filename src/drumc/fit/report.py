"""What ``drumc fit`` prints and writes: a text table, JSON, an orchestra stroke, a plot."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from ..physics.engine import simulate
from ..physics.spec import Restore
from ..physics.stick import STICK_PRESETS
from .onsets import Onsets
from .solve import Fit

PLAYED_REST_THRESHOLD = 0.05  # rad/s: the written stroke rests like the library's strokes
MAX_STROKE_S = 30.0  # the written stroke is simulated at most this long to find its rest
POOR_GRIP = 0.1  # a grip whose uncertainty exceeds this share (plus 5 m/s²) is flagged


def stroke_name(source: str) -> str:
    """A playable orchestra name from a file name (letters, digits, _; no leading _ or digit)."""
    name = re.sub(r"\W+", "_", Path(source).stem).strip("_") or "fitted"
    return f"s_{name}" if name[0].isdigit() else name


def _number(value: float | None, digits: int) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _line(label: str, value: float, sd, digits: int, unit: str) -> str:
    if sd is None:
        return f"  {label:<12} {value:.{digits}f}{unit} (fixed)"
    return f"  {label:<12} {value:.{digits}f} ± {_number(sd, digits)}{unit}"


def text(fit: Fit, onsets: Onsets, source: str) -> str:
    """The fitted values with their uncertainties, and the residual of every onset."""
    u = fit.uncertainties
    n, k = len(fit.onset_times), int(fit.matched.sum())
    lines = [
        f"{source}: {n} onsets"
        + (f" ({len(onsets.dropped)} stray dropped)" if onsets.dropped else ""),
        f"fit: {k} of {n} onsets paired, rms residual {fit.rms * 1e3:.3f} ms, "
        f"{fit.evaluations} simulations",
        _line("restitution", fit.restitution, u["restitution"], 5, ""),
    ]
    for i, (g, sd) in enumerate(zip(fit.grip, u["grip"], strict=True)):
        at = f" at {fit.grip_times[i]:.3f} s" if len(fit.grip) > 1 else ""
        lines.append(_line("grip" + at, g, sd, 1, " m/s²"))
    lines.append(_line("theta0", fit.theta0, u["theta0"], 4, " rad"))
    lines.append(_line("omega0", fit.omega0, u["omega0"], 3, " rad/s"))
    latency = _line("latency", fit.latency * 1e3, _ms(u["latency_s"]), 2, " ms")
    lines.append(latency + f" (after {fit.setup.trigger:g} s)")
    lines += _warnings(fit)
    lines.append("  onset    time_s      model_s     residual_ms")
    columns = zip(fit.onset_times, fit.model_times, fit.residuals, strict=True)
    for i, (t, m, r) in enumerate(columns, 1):
        tag = "" if fit.matched[i - 1] else "  unpaired (extra onset?)"
        lines.append(f"  {i:5d}  {t:10.6f}  {m:10.6f}  {r * 1e3:+10.3f}{tag}")
    for t in fit.missed:
        lines.append(f"  missed: the model has an impact at {t:.6f} s that no onset matches")
    return "\n".join(lines)


def _ms(value):
    return None if value is None else value * 1e3


def _warnings(fit: Fit) -> list[str]:
    sds = fit.uncertainties["grip"]
    poor = any(
        sd is not None and sd > POOR_GRIP * abs(g) + 5 for g, sd in zip(fit.grip, sds, strict=True)
    )
    if not poor or fit.setup.theta0 is not None:
        return []
    return [
        "  note: onset times fix the grip only weakly (it trades off against theta0, "
        "docs/fit.md); give --theta0 if the starting angle is known"
    ]


def as_json(fit: Fit, onsets: Onsets, source: str, rate: int | None) -> str:
    """The fit as a JSON document (numbers in SI: s, rad, rad/s, m/s²)."""
    u = fit.uncertainties
    constant = len(fit.grip) == 1
    doc = {
        "source": source,
        "sample_rate_hz": rate,
        "converged": True,
        "restitution": fit.restitution,
        "grip": fit.grip[0] if constant else list(fit.grip),
        "grip_times_s": None if constant else list(fit.grip_times),
        "theta0": fit.theta0,
        "omega0": fit.omega0,
        "latency_s": fit.latency,
        "trigger_s": fit.setup.trigger,
        "uncertainties": {
            "restitution": _finite(u["restitution"]),
            "grip": _grip_sd(u["grip"], constant),
            "theta0": _finite(u["theta0"]),
            "omega0": _finite(u["omega0"]),
            "latency_s": _finite(u["latency_s"]),
        },
        "fixed": [name for name in ("theta0", "omega0") if getattr(fit.setup, name) is not None],
        "rms_residual_s": fit.rms,
        "residuals_s": [_finite(r) for r in fit.residuals],
        "onsets": [
            {
                "time_s": float(t),
                "level": _finite(level),
                "model_time_s": _finite(m),
                "residual_s": _finite(r),
                "paired": bool(p),
            }
            for t, level, m, r, p in zip(
                fit.onset_times,
                onsets.levels,
                fit.model_times,
                fit.residuals,
                fit.matched,
                strict=True,
            )
        ],
        "missed_impacts_s": list(fit.missed),
        "dropped_onsets_s": list(onsets.dropped),
        "evaluations": fit.evaluations,
    }
    return json.dumps(doc, indent=2)


def _finite(value) -> float | None:
    """A JSON number, or null for a missing, fixed or undeterminable value."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _grip_sd(sds, constant: bool):
    if not sds:
        return None
    return _finite(sds[0]) if constant else [_finite(v) for v in sds]


def played_length(fit: Fit) -> int:
    """Samples for the written stroke: its bounces until rest, the restore, a margin."""
    probe = fit.stroke(int(MAX_STROKE_S * 1000), restore=None, rest_threshold=PLAYED_REST_THRESHOLD)
    hits = simulate(probe).impact_times
    last = float(hits[-1]) if hits.size else 0.0
    return int(math.ceil((last + Restore().duration + 0.1) * 1000))


def orchestra(fit: Fit, name: str, source: str) -> str:
    """An orchestra defining the fitted stroke ``name`` (its drum is ``name``_drum)."""
    setup = fit.setup
    stick = next((k for k, v in STICK_PRESETS.items() if v == setup.stick), None)
    lines = [
        f"; fitted by `drumc fit` from {Path(source).name}: {len(fit.onset_times)} onsets, "
        f"{int(fit.matched.sum())} paired, rms residual {fit.rms * 1e3:.3f} ms",
        f"; restitution {fit.restitution:.5f}, grip {', '.join(f'{g:.1f}' for g in fit.grip)} "
        f"m/s², theta0 {fit.theta0:.4f} rad, latency {fit.latency * 1e3:.2f} ms "
        "(uncertainties: drumc fit --json)",
    ]
    if stick is None:
        s = setup.stick
        stick = f"{name}_stick"
        lines.append(
            f"stick {stick} length={s.length:.6g}m pivot={s.pivot:.6g}m com={s.com:.6g}m "
            f"thumb={s.thumb:.6g}m mass={s.mass:.6g}kg"
        )
    lines.append(
        f"drum  {name}_drum from=snare height={setup.drum_height:.6g}m "
        f"restitution={fit.restitution:.5f}"
    )
    lines.append(
        f"stroke {name} stick={stick} drum={name}_drum theta0={fit.theta0:.5f}rad "
        f"omega0={fit.omega0:.4f}rad/s grip={_grip_text(fit)} gravity={setup.gravity:g}m/s² "
        f"length={played_length(fit)}smp"
    )
    return "\n".join(lines) + "\n"


def _grip_text(fit: Fit) -> str:
    if len(fit.grip) == 1:
        return f"{fit.grip[0]:.2f}m/s²"
    points = ", ".join(f"{t:.4f}s {g:.2f}" for t, g in zip(fit.grip_times, fit.grip, strict=True))
    return f"curve({points})"


def plot(fit: Fit, path: Path, title: str) -> None:
    """Measured vs fitted onsets on the fitted stroke's angle, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    offset = fit.latency + fit.setup.trigger
    length = int(math.ceil((fit.onset_times[-1] - offset + 0.3) * 1000))
    result = simulate(fit.stroke(max(length, 2)))
    t = np.arange(len(result.angles)) / result.rate + offset
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    top.plot(t, result.angles, lw=1, color="0.2", label="fitted stroke")
    top.axhline(result.floor, color="0.6", lw=0.8, ls="--", label="drumhead")
    top.plot(
        result.impact_times + offset,
        np.full(len(result.impact_times), result.floor),
        "o",
        ms=5,
        mfc="none",
        color="tab:blue",
        label="model impacts",
    )
    paired = fit.matched
    top.plot(
        fit.onset_times[paired],
        np.full(int(paired.sum()), result.floor),
        "^",
        color="tab:orange",
        ms=6,
        label="measured onsets",
    )
    if (~paired).any():
        top.plot(
            fit.onset_times[~paired],
            np.full(int((~paired).sum()), result.floor),
            "x",
            color="tab:red",
            ms=8,
            label="unpaired onsets",
        )
    top.set_ylabel("angle (rad)")
    top.set_title(title)
    top.legend(loc="upper right", fontsize=8)
    bottom.stem(fit.onset_times, fit.residuals * 1e3, basefmt=" ")
    bottom.set_ylabel("residual (ms)")
    bottom.set_xlabel("recording time (s)")
    fig.tight_layout()
    fig.savefig(path, format=path.suffix.lstrip(".") or "png", dpi=120)
    plt.close(fig)
