"""``drumc tune SCORE``: PID gains per stroke (thesis 7.1), written as a gain table.

Searches kp, ki, kd for each stroke the score plays (``drumc.preview.tune``),
writes ``NAME.gains.toml`` (read by ``drumc preview --gains``) and prints
the before and after figures per stroke and for the whole score.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..limits import flag
from ..outputs import atomic_write, writable_folder
from ..preview.schedule import format_gains
from ..preview.tune import MAX_EVALUATIONS, Tuning, tune
from ..render.publish import score_name
from .preview import add_plant_arguments, plain, setup


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "tune",
        help="find PID gains per stroke that make the arm play a score better",
        description="Search kp, ki and kd for each stroke of SCORE (scipy's bounded "
        "Nelder-Mead) to minimise the first-impact lag and the tracking error within the "
        "torque limit, on the plant of drumc preview. Writes NAME.gains.toml for "
        "'drumc preview --gains' and prints the figures before and after.",
    )
    add_plant_arguments(parser)
    parser.add_argument(
        "-o", "--output", metavar="DIR", default=".", help="folder for NAME.gains.toml (default .)"
    )
    parser.add_argument(
        "--evaluations",
        type=flag(int, 1, 100_000),
        default=MAX_EVALUATIONS,
        metavar="N",
        help=f"loop simulations per stroke (default {MAX_EVALUATIONS})",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.set_defaults(run=run, gains=None)


def run(args) -> int:
    if args.evaluations < 1:
        from ..errors import ParameterError

        raise ParameterError(f"--evaluations must be >= 1, got {args.evaluations}")
    writable_folder(args.output)
    compilation, plant, arm, _ = setup(args)
    started = time.perf_counter()
    tuning = tune(compilation, plant, arm, args.evaluations)
    seconds = time.perf_counter() - started
    name = score_name(args.file)
    target = Path(args.output) / f"{name}.gains.toml"
    header = (
        f"drumc tune: PID gains per stroke for {args.file} on plant {plant.name} "
        f"({'with' if plant.feedforward else 'no'} feedforward).\n"
        "Read by 'drumc preview --gains FILE'. Gains at the stick: kp N·m/rad, "
        "ki N·m/(rad·s), kd N·m·s/rad.\nbefore/after: the figures of drumc preview "
        "with the starting gains and with this table."
    )
    with atomic_write(target, encoding="utf-8", newline="\n") as handle:
        handle.write(format_gains(tuning.table, header))
    if args.json:
        print(json.dumps(plain(tuning.table.figures), indent=2, allow_nan=False))
    else:
        print(format_tuning(name, tuning, plant, seconds))
    print(f"wrote {target}", file=sys.stderr)
    return 0


def format_tuning(name: str, tuning: Tuning, plant, seconds: float) -> str:
    table = tuning.table
    d = table.default
    lines = [
        f"tune {name}: plant {plant.name}, {len(tuning.strokes)} strokes from kp {d.kp:g} "
        f"ki {d.ki:g} kd {d.kd:g}, {'with' if plant.feedforward else 'no'} feedforward "
        f"({seconds:.1f} s)",
        f"  {'stroke':<12}{'notes':>6}{'kp':>9}{'ki':>9}{'kd':>8}   {'misses':<8}"
        f"{'lag RMS ms':<16}saturated ms",
    ]
    for stroke, figures in table.figures["stroke"].items():
        g = table.for_stroke(stroke)
        b, a = figures["before"], figures["after"]
        lines.append(
            f"  {stroke:<12}{figures['notes']:>6}{g.kp:>9.3g}{g.ki:>9.3g}{g.kd:>8.3g}   "
            f"{b['misses']} → {a['misses']:<4}"
            f"{_arrow(b['first_hit_lag_rms_ms'], a['first_hit_lag_rms_ms']):<16}"
            f"{b['saturated_ms']:.0f} → {a['saturated_ms']:.0f}"
        )
    b, a = table.figures["summary"]["before"], table.figures["summary"]["after"]
    lines.append(
        f"whole score: misses {b['misses']} → {a['misses']}, first-impact lag RMS "
        f"{_arrow(b['first_hit_lag_rms_ms'], a['first_hit_lag_rms_ms'])} ms, worst lag "
        f"{_arrow(b['worst_lag_ms'], a['worst_lag_ms'], '+.2f')} ms, tracking RMS "
        f"{_arrow(b['tracking_rms_rad'], a['tracking_rms_rad'], '.4f')} rad, commanded impacts "
        f"struck {b['onsets_struck']} → {a['onsets_struck']}, saturated "
        f"{b['saturated_ms']:.0f} → {a['saturated_ms']:.0f} ms"
    )
    return "\n".join(lines)


def _arrow(before, after, spec: str = ".2f") -> str:
    def show(v):
        return "-" if v is None else format(v, spec)

    return f"{show(before)} → {show(after)}"
