"""``drumc listen-test``: ``export PLAN -o DIR`` and ``analyze RESPONSES --key KEY``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import ParameterError
from ..limits import MAX_GUESSER_RUNS, MAX_SEED, flag
from ..outputs import writable_folder


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "listen-test",
        help="export listening-test stimuli from a plan; analyse the answers",
        description="Run a human-vs-drumc listening test in two commands: export the "
        "participant folders from a plan, then analyse the filled-in response sheets.",
    )
    sub = parser.add_subparsers(dest="listen_command", metavar="ACTION")
    sub.required = True
    _register_export(sub)
    _register_analyze(sub)


def _register_export(sub) -> None:
    p = sub.add_parser(
        "export",
        help="plan file -> participant folders, answer key, log",
        description="Validate the plan and every stimulus, then write DIR "
        "atomically: DIR/P01/... (stimuli, playlist.m3u, trials.csv, "
        "responses.csv), DIR/answer_key.csv, DIR/export_log.json.",
    )
    p.add_argument("plan", metavar="PLAN", help="plan file (.toml or .json)")
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="replace an existing export in DIR")
    p.set_defaults(run=run_export)


def _register_analyze(sub) -> None:
    p = sub.add_parser(
        "analyze",
        help="response sheets + answer key -> report",
        description="Descriptive figures, the thesis's Welch test against "
        "simulated guessers, an exact binomial test, a listener-level t-test "
        "and an equivalence test (TOST) with the trials it would need.",
    )
    p.add_argument(
        "responses",
        metavar="RESPONSES",
        nargs="+",
        help="CSV file(s): participant,trial,answer,confidence,similarity",
    )
    p.add_argument(
        "--key",
        metavar="KEY",
        required=True,
        help="answer key CSV: participant,trial,human,stroke_type",
    )
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.add_argument(
        "--runs",
        type=flag(int, 1, MAX_GUESSER_RUNS),
        default=50_000,
        metavar="N",
        help="simulated guessing experiments for the Welch test (default 50000)",
    )
    p.add_argument(
        "--seed",
        type=flag(int, 0, MAX_SEED),
        default=0,
        metavar="S",
        help="seed of the guesser simulation (default 0)",
    )
    p.add_argument(
        "--bounds",
        type=_bounds,
        default=(0.4, 0.6),
        metavar="LO,HI",
        help="equivalence bounds on the proportion correct (default 0.4,0.6)",
    )
    p.set_defaults(run=run_analyze)


def _bounds(text: str) -> tuple[float, float]:
    try:
        low, high = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO,HI such as 0.4,0.6 (got {text!r})") from None
    if not 0 < low < 0.5 < high < 1:
        raise argparse.ArgumentTypeError(f"need 0 < LO < 0.5 < HI < 1 (got {text!r})")
    return low, high


def run_export(args) -> int:
    from ..listen.export import export

    writable_folder(Path(args.output).parent, "export's parent folder")
    summary = export(args.plan, args.output, force=args.force)
    print(
        f"exported {summary.pairs} pairs for {summary.participants} participants to "
        f"{summary.out} ({summary.files} files, seed {summary.seed})"
    )
    print(f"answer key: {summary.out / 'answer_key.csv'} (keep it away from the participants)")
    for note in summary.notes:
        print(f"note: {note}")
    return 0


def run_analyze(args) -> int:
    from ..listen.analyze import analyze
    from ..listen.report import format_report
    from ..listen.responses import load_trials

    if args.runs < 1:
        raise ParameterError(f"--runs must be >= 1 (got {args.runs})")
    trials = load_trials(args.responses, args.key)
    report = analyze(trials, runs=args.runs, seed=args.seed, bounds=args.bounds)
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=False))
    else:
        print(format_report(report), end="")
    return 0
