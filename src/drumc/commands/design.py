"""``drumc design --onsets T1,T2,… [--speeds V1,V2,…] [--targets FILE.csv] [--name NAME]
[--main-hit N] [-o FILE.orc] [--plot FILE.png] [--json]``: a bounce stroke whose
impacts land on target times and speeds (docs/fit.md, "Designing a stroke")."""

from __future__ import annotations

import argparse
import csv
import importlib.util
import shlex
from pathlib import Path

from ..errors import ParameterError
from ..fit import design_report as report
from ..fit.design import MAX_TARGETS, DesignSetup, Target, design
from ..fit.report import stroke_name
from ..limits import check_number, flag
from ..outputs import atomic_path, atomic_write
from ..physics.stick import STICK_PRESETS
from ..sources import read_text

MAX_ONSET_S = 60.0  # s into the stroke: an ornament lasts milliseconds, a roll seconds


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "design",
        help="solve a stroke's start and grip so its impacts land on target times and speeds",
        description="Design a bounce stroke from targets: the times of its impacts after the "
        "stroke begins and, optionally, their speeds. drumc solves the starting angle and a "
        "stepped grip on the exact physics, checks every hit with the engine (within 1 ms "
        "and 2 %%), and prints the stroke as an orchestra line.",
    )
    p.add_argument("--onsets", metavar="T1,T2,…", help="target impact times, s after the start")
    p.add_argument(
        "--speeds",
        metavar="V1,V2,…",
        help="target impact speeds, rad/s, one per onset; '-' leaves one free",
    )
    p.add_argument(
        "--targets",
        type=Path,
        metavar="FILE.csv",
        help="targets from a CSV file: a time_s column and an optional speed_rad_s column",
    )
    p.add_argument("--name", default="designed", help="the stroke's name (default designed)")
    p.add_argument(
        "--main-hit",
        type=flag(int, 1, MAX_TARGETS),
        default=1,
        metavar="N",
        help="the hit a note of the stroke lands on (default 1; a flam's is 2)",
    )
    p.add_argument(
        "--omega0",
        type=flag(float, -60.0, 60.0, "rad/s"),
        default=0.0,
        metavar="RAD_PER_S",
        help="the stroke's starting speed (default 0: a drop from rest)",
    )
    p.add_argument("--stick", choices=STICK_PRESETS, default="miniball", help="stick preset")
    p.add_argument("--json", action="store_true", help="print the design as JSON")
    p.add_argument("-o", "--output", type=Path, metavar="FILE.orc", help="write the stroke")
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="plot target vs achieved")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    _check_outputs(args)
    targets = _targets(args)
    setup = DesignSetup(stick=STICK_PRESETS[args.stick], omega0=args.omega0, main_hit=args.main_hit)
    d = design(targets, setup)
    command = "drumc design " + shlex.join(_reproduce(args, targets))
    text = report.orchestra(d, args.name, command)
    if args.plot:
        with atomic_path(args.plot) as tmp:
            report.plot(d, tmp, f"{args.name}: target and achieved hits")
    if args.output:
        with atomic_write(args.output, "w", encoding="utf-8") as handle:
            handle.write(text)
    print(report.as_json(d, args.name) if args.json else report.text(d, args.name) + "\n" + text)
    return 0


def _check_outputs(args) -> None:
    if stroke_name(args.name) != args.name:
        raise ParameterError(
            f"--name {args.name!r} is not a playable stroke name (letters, digits and _, "
            "not starting with a digit or _)"
        )
    if args.output and args.output.suffix.lower() != ".orc":
        raise ParameterError(f"-o {args.output}: the design is written as an orchestra (.orc)")
    if args.plot:
        if args.plot.suffix.lower() not in (".png", ".svg", ".pdf"):
            raise ParameterError(f"--plot {args.plot}: a plot is .png, .svg or .pdf")
        if importlib.util.find_spec("matplotlib") is None:
            raise ParameterError("plotting needs matplotlib: pip install 'drumc[plot]'")


def _targets(args) -> list[Target]:
    if (args.onsets is None) == (args.targets is None):
        raise ParameterError("give the targets with either --onsets or --targets FILE.csv")
    if args.targets is not None:
        if args.speeds is not None:
            raise ParameterError("--speeds goes with --onsets; a targets file has its own column")
        times, speeds = _read_csv(args.targets)
    else:
        times = [_number(x, "--onsets", 0.0, MAX_ONSET_S, "s") for x in _items(args.onsets)]
        speeds = [None] * len(times)
        if args.speeds is not None:
            speeds = [_speed(x, "--speeds") for x in _items(args.speeds)]
            if len(speeds) != len(times):
                raise ParameterError(
                    f"--speeds gives {len(speeds)} values for {len(times)} onsets: one per "
                    "onset ('-' leaves one free)"
                )
    if not 1 <= len(times) <= MAX_TARGETS:
        raise ParameterError(f"a design takes 1 to {MAX_TARGETS} targets, got {len(times)}")
    return [Target(t, v) for t, v in zip(times, speeds, strict=True)]


def _items(text: str) -> list[str]:
    return [x.strip() for x in text.split(",")]


def _number(text: str, what: str, lo: float, hi: float, unit: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{what}: expected a number, got {text[:40]!r}") from None
    return check_number(value, f"{what} value", lo, hi, unit)


def _speed(text: str, what: str) -> float | None:
    return None if text in ("-", "") else _number(text, what, 1e-3, 60.0, "rad/s")


def _read_csv(path: Path) -> tuple[list[float], list[float | None]]:
    rows = list(csv.reader(read_text(path, "targets file").splitlines()))
    if not rows or "time_s" not in [c.strip() for c in rows[0]]:
        raise ParameterError(f"{path}: the first line must name the columns (time_s[,speed_rad_s])")
    header = [c.strip() for c in rows[0]]
    ti = header.index("time_s")
    vi = header.index("speed_rad_s") if "speed_rad_s" in header else None
    times, speeds = [], []
    for n, row in enumerate(rows[1:], 2):
        if not any(c.strip() for c in row):
            continue
        where = f"{path}:{n}"
        cell = row[ti] if ti < len(row) else ""
        times.append(_number(cell.strip(), f"{where}: time_s", 0.0, MAX_ONSET_S, "s"))
        speed = row[vi].strip() if vi is not None and vi < len(row) else ""
        speeds.append(_speed(speed, f"{where}: speed_rad_s"))
    return times, speeds


def _reproduce(args, targets: list[Target]) -> list[str]:
    """The arguments that design the same stroke again (for the orchestra's comment)."""
    out = ["--onsets", ",".join(f"{t.time:g}" for t in targets)]
    if any(t.speed is not None for t in targets):
        out += ["--speeds", ",".join("-" if t.speed is None else f"{t.speed:g}" for t in targets)]
    out += ["--name", args.name]
    out += ["--main-hit", str(args.main_hit)] if args.main_hit != 1 else []
    out += ["--omega0", f"{args.omega0:g}"] if args.omega0 else []
    out += ["--stick", args.stick] if args.stick != "miniball" else []
    return out
