"""``drumc sweep GRID.toml -j N -o DIR``: render a grid of stroke parameters in parallel
(docs/sweep.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import ParameterError
from ..sweep.grid import PARAMETERS, load_grid
from ..sweep.parallel import BACKENDS, check_backend
from ..sweep.run import run_sweep, terminal_progress


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="render a grid (or random sample) of stroke parameters in parallel -> DIR",
        description="Simulate every point of GRID.toml (through the stroke cache) and write "
        "DIR/results.csv (one row per point: its parameters, impact count, duration, first "
        "and last impact speed, bounce-interval statistics) and, if [render] asks, each "
        "point's angle stream and audio. A rerun into the same DIR reuses what is unchanged.",
        epilog=f"parameters: {', '.join(PARAMETERS)}",
    )
    p.add_argument("grid", metavar="GRID.toml", type=Path, help="the grid (docs/sweep.md)")
    p.add_argument("-o", "--output", metavar="DIR", type=Path, required=True, help="output folder")
    p.add_argument(
        "-j",
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="parallel jobs (default 1; -1: every core or cluster worker)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        help="run on a cluster through joblib: dask or ray (their extras)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="dask scheduler address (default $DASK_SCHEDULER_ADDRESS, else a "
        "local cluster of N workers)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.jobs == 0 or args.jobs < -1:
        raise ParameterError(f"-j must be a positive number of jobs or -1, got {args.jobs}")
    if args.scheduler and args.backend != "dask":
        raise ParameterError("--scheduler applies to --backend dask only")
    check_backend(args.jobs, args.backend)
    grid = load_grid(args.grid)
    if args.output.exists() and not args.output.is_dir():
        raise ParameterError(f"-o {args.output}: exists and is not a folder")
    summary = run_sweep(
        grid, args.output, args.jobs, args.backend, terminal_progress(), args.scheduler
    )
    print(
        f"sweep: {summary.points} points ({summary.rendered} rendered, {summary.reused} "
        f"reused) in {summary.seconds:.1f} s with {args.jobs} job"
        f"{'s' if args.jobs != 1 else ''} -> {args.output / 'results.csv'}"
        + (f" and {summary.files} files" if summary.files else "")
    )
    return 0
