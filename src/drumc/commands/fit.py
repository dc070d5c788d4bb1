"""``drumc fit RECORDING [--json] [-o FILE.orc|FILE.png] [--onsets FILE.csv]``:
learn one multiple-bounce stroke from a recording (docs/fit.md)."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from ..errors import ParameterError
from ..fit import report
from ..fit.model import FitSetup
from ..fit.onsets import detect_onsets, one_stroke, read_onsets_csv
from ..fit.recording import read_recording
from ..fit.solve import fit_onsets
from ..outputs import atomic_path, atomic_write
from ..physics.stick import SNARE, STICK_PRESETS

ORCHESTRA_SUFFIXES = (".orc",)
PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "fit",
        help="fit a stroke's restitution, grip, start and latency to a recording",
        description="Detect the onsets of one multiple-bounce stroke in RECORDING (or read "
        "them with --onsets) and fit the bounce model to them by robust least squares: "
        "restitution, grip, theta0, and the recording's latency. Prints the values with "
        "their uncertainties and the residual of every onset.",
    )
    p.add_argument("recording", nargs="?", metavar="RECORDING", help="a sound file (WAV …)")
    p.add_argument(
        "--onsets",
        metavar="FILE.csv",
        type=Path,
        help="fit these onset times instead (a time_s column, or times in column 1)",
    )
    p.add_argument("--json", action="store_true", help="print the fit as JSON")
    p.add_argument(
        "-o",
        "--output",
        action="append",
        type=Path,
        default=[],
        metavar="FILE",
        help="write FILE.orc (a stroke definition) or FILE.png "
        "(measured vs fitted onsets); repeatable",
    )
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="draw the plot to FILE.png")
    p.add_argument("--name", help="the stroke's name in FILE.orc (default: from the file name)")
    g = p.add_argument_group("model")
    g.add_argument(
        "--grip-knots",
        type=int,
        default=1,
        metavar="K",
        help="fit the grip as a linear curve through K values (default 1: constant)",
    )
    g.add_argument(
        "--theta0",
        type=float,
        metavar="RAD",
        help="the known starting angle (then the grip is well determined)",
    )
    g.add_argument(
        "--omega0",
        default="0",
        metavar="RAD_PER_S|free",
        help="the starting speed (default 0), or 'free' to fit it",
    )
    g.add_argument(
        "--trigger",
        type=float,
        default=0.0,
        metavar="S",
        help="recording time at which the stroke was commanded (latency counts from it; default 0)",
    )
    g.add_argument("--stick", choices=STICK_PRESETS, default="miniball", help="stick preset")
    g.add_argument(
        "--drum-height",
        type=float,
        default=SNARE.height,
        metavar="M",
        help=f"pivot height above the head (default {SNARE.height:g})",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    targets = _targets(args)
    onsets, source, rate = _onsets(args)
    fit = fit_onsets(onsets.times, _setup(args))
    name = args.name or report.stroke_name(source)
    _write(fit, targets, name, source)
    print(
        report.as_json(fit, onsets, source, rate) if args.json else report.text(fit, onsets, source)
    )
    return 0


def _targets(args) -> list[Path]:
    """Every output file, checked before any work is done."""
    targets = list(args.output) + ([args.plot] if args.plot else [])
    for target in targets:
        suffix = target.suffix.lower()
        if suffix not in ORCHESTRA_SUFFIXES + PLOT_SUFFIXES:
            raise ParameterError(
                f"-o {target}: write an orchestra (.orc) or a plot (.png, .svg, .pdf)"
            )
        if args.plot == target and suffix not in PLOT_SUFFIXES:
            raise ParameterError(f"--plot {target}: a plot is .png, .svg or .pdf")
        if suffix in PLOT_SUFFIXES and importlib.util.find_spec("matplotlib") is None:
            raise ParameterError("plotting needs matplotlib: pip install 'drumc[plot]'")
    if args.name is not None and report.stroke_name(args.name) != args.name:
        raise ParameterError(
            f"--name {args.name!r} is not a playable stroke name (letters, digits and _, "
            "not starting with a digit or _)"
        )
    return targets


def _onsets(args):
    if (args.recording is None) == (args.onsets is None):
        raise ParameterError("give either a RECORDING or --onsets FILE.csv (one of them)")
    if args.onsets is not None:
        source = str(args.onsets)
        return one_stroke(read_onsets_csv(args.onsets), source), source, None
    recording = read_recording(args.recording)
    return one_stroke(detect_onsets(recording), args.recording), args.recording, recording.rate


def _setup(args) -> FitSetup:
    if args.omega0 == "free":
        omega0 = None
    else:
        try:
            omega0 = float(args.omega0)
        except ValueError:
            raise ParameterError(
                f"--omega0 takes a number (rad/s) or 'free', got {args.omega0!r}"
            ) from None
    return FitSetup(
        stick=STICK_PRESETS[args.stick],
        drum_height=args.drum_height,
        grip_knots=args.grip_knots,
        theta0=args.theta0,
        omega0=omega0,
        trigger=args.trigger,
    )


def _write(fit, targets: list[Path], name: str, source: str) -> None:
    """Every file atomically; the orchestra text is made before anything is written."""
    orchestras = [t for t in targets if t.suffix.lower() in ORCHESTRA_SUFFIXES]
    text = report.orchestra(fit, name, source) if orchestras else ""
    for target in targets:
        if target.suffix.lower() in PLOT_SUFFIXES:
            with atomic_path(target) as tmp:
                report.plot(fit, tmp, f"{name}: measured and fitted onsets")
    for target in orchestras:
        with atomic_write(target, "w", encoding="utf-8") as handle:
            handle.write(text)
