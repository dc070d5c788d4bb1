"""``drumc tune SCORE``: PID gains per stroke (thesis 7.1), written as a gain table.

Searches kp, ki, kd for each stroke the score plays (``drumc.preview.tune``),
writes ``NAME.gains.toml`` (read by ``drumc preview --gains``) and prints
the before and after figures per stroke and for the whole score.  A kit score
is tuned arm by arm, each on its own loop as ``drumc preview`` runs it (its
controller's plant, its stick, the heads of its drums); the file then holds a
table per arm, ``[arm.NAME.default]``, ``[arm.NAME.stroke.STROKE]``, ...
``--arm NAME`` tunes one arm and keeps the other arms' tables of the file it
replaces.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..compiler import compile_score
from ..ensemble import ArmCompilation, KitCompilation
from ..errors import ParameterError
from ..limits import flag
from ..outputs import atomic_write, writable_folder
from ..preview.schedule import GainTable, format_arm_gains, format_gains, load_gain_file
from ..preview.tune import MAX_EVALUATIONS, Tuning, tune
from ..render.publish import score_name
from .preview import add_plant_arguments, plain, prepared


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "tune",
        help="find PID gains per stroke that make the arm play a score better",
        description="Search kp, ki and kd for each stroke of SCORE (scipy's bounded "
        "Nelder-Mead) to minimise the first-impact lag and the tracking error within the "
        "torque limit, on the plant of drumc preview. Writes NAME.gains.toml for "
        "'drumc preview --gains' and prints the figures before and after. A kit score is "
        "tuned arm by arm, each on its own loop, and the file holds a table per arm.",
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
    parser.add_argument(
        "--arm",
        metavar="NAME",
        help="on a kit score, tune this arm alone, keeping the other arms' tables of an "
        "existing NAME.gains.toml (default: every arm)",
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.set_defaults(run=run, gains=None)


HEADER = (
    "Read by 'drumc preview --gains FILE'. Gains at the stick: kp N·m/rad, "
    "ki N·m/(rad·s), kd N·m·s/rad.\nbefore/after: the figures of drumc preview "
    "with the starting gains and with this table."
)


def run(args) -> int:
    if args.evaluations < 1:
        raise ParameterError(f"--evaluations must be >= 1, got {args.evaluations}")
    writable_folder(args.output)
    compilation = compile_score(args.file)
    name = score_name(args.file)
    target = Path(args.output) / f"{name}.gains.toml"
    if isinstance(compilation, KitCompilation):
        return run_kit(args, compilation, name, target)
    if args.arm is not None:
        raise ParameterError(f"--arm {args.arm}: {args.file} plays one stick, not a kit")
    plant, arm, _ = prepared(args, compilation)
    started = time.perf_counter()
    tuning = tune(compilation, plant, arm, args.evaluations)
    seconds = time.perf_counter() - started
    header = (
        f"drumc tune: PID gains per stroke for {args.file} on plant {plant.name} "
        f"({'with' if plant.feedforward else 'no'} feedforward).\n{HEADER}"
    )
    with atomic_write(target, encoding="utf-8", newline="\n") as handle:
        handle.write(format_gains(tuning.table, header))
    if args.json:
        print(json.dumps(plain(tuning.table.figures), indent=2, allow_nan=False))
    else:
        print(format_tuning(name, tuning, plant, seconds))
    print(f"wrote {target}", file=sys.stderr)
    return 0


def run_kit(args, kit: KitCompilation, name: str, target: Path) -> int:
    """Every arm (or ``--arm``'s) tuned on its own loop; one file, a table per arm."""
    arms = chosen_arms(args.arm, kit)
    kept = kept_tables(target, args.arm, list(kit.arms)) if args.arm is not None else {}
    # Every arm's plant and gains (a kept table's too) are checked before the first search.
    setups = {arm: prepared(args, compilation)[:2] for arm, compilation in arms.items()}
    for arm, table in kept.items():
        prepared(args, kit.arms[arm], table)
    tunings: dict[str, Tuning] = {}
    blocks = []
    for arm, compilation in arms.items():
        plant, loop_arm = setups[arm]
        started = time.perf_counter()
        tunings[arm] = tune(compilation, plant, loop_arm, args.evaluations)
        seconds = time.perf_counter() - started
        blocks.append(format_tuning(f"{name} arm {arm}", tunings[arm], plant, seconds, arm))
    tables = {
        arm: tunings[arm].table if arm in tunings else kept[arm]
        for arm in kit.arms
        if arm in tunings or arm in kept
    }
    tuned = ", ".join(
        f"arm {arm} on plant {plant.name} ({'with' if plant.feedforward else 'no'} feedforward)"
        for arm, (plant, _) in setups.items()
    )
    header = f"drumc tune: PID gains per stroke for {args.file}, a table per arm: {tuned}."
    if kept:
        header += f"\nKept from the file this replaced: {_arms(a for a in tables if a in kept)}."
    with atomic_write(target, encoding="utf-8", newline="\n") as handle:
        handle.write(format_arm_gains(tables, f"{header}\n{HEADER}"))
    if args.json:
        figures = {arm: t.table.figures for arm, t in tunings.items()}
        print(json.dumps(plain({"arms": figures}), indent=2, allow_nan=False))
    else:
        print("\n".join(blocks))
    if kept:
        print(f"drumc: kept the tables of {_arms(kept)} from {target}", file=sys.stderr)
    print(f"wrote {target}", file=sys.stderr)
    return 0


def chosen_arms(arm: str | None, kit: KitCompilation) -> dict[str, ArmCompilation]:
    """The kit's arms to tune: every arm, or ``--arm``'s alone."""
    if arm is None:
        return dict(kit.arms)
    if arm not in kit.arms:
        raise ParameterError(f"--arm {arm}: the kit's arms are {', '.join(kit.arms)}")
    return {arm: kit.arms[arm]}


def kept_tables(target: Path, arm: str, arms: list[str]) -> dict[str, GainTable]:
    """With ``--arm``: the other arms' tables of the per-arm file ``target``, if there is one
    (read and checked as ``drumc preview --gains`` reads it)."""
    if not target.exists():
        return {}
    existing = load_gain_file(target)
    if existing.single is not None:
        raise ParameterError(
            f"--arm {arm}: {target} is one gain table for every arm alike, not a table per "
            "arm to keep the other arms of; tune every arm (no --arm), or move it away"
        )
    return {a: t for a, t in existing.for_kit(arms, complete=False).items() if a != arm}


def format_tuning(name: str, tuning: Tuning, plant, seconds: float, arm: str | None = None):
    table = tuning.table
    d = table.default
    lines = [
        f"tune {name}: plant {plant.name}, {_count(len(tuning.strokes), 'stroke')} from "
        f"kp {d.kp:g} ki {d.ki:g} kd {d.kd:g}, {'with' if plant.feedforward else 'no'} feedforward "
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
    whole = "whole score" if arm is None else f"arm {arm}, whole score"
    lines.append(
        f"{whole}: misses {b['misses']} → {a['misses']}, first-impact lag RMS "
        f"{_arrow(b['first_hit_lag_rms_ms'], a['first_hit_lag_rms_ms'])} ms, worst lag "
        f"{_arrow(b['worst_lag_ms'], a['worst_lag_ms'], '+.2f')} ms, tracking RMS "
        f"{_arrow(b['tracking_rms_rad'], a['tracking_rms_rad'], '.4f')} rad, commanded impacts "
        f"struck {b['onsets_struck']} → {a['onsets_struck']}, saturated "
        f"{b['saturated_ms']:.0f} → {a['saturated_ms']:.0f} ms"
    )
    return "\n".join(lines)


def _arms(names) -> str:
    names = list(names)
    return f"arm{'s' if len(names) > 1 else ''} {', '.join(names)}"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _arrow(before, after, spec: str = ".2f") -> str:
    def show(v):
        return "-" if v is None else format(v, spec)

    return f"{show(before)} → {show(after)}"
