"""``drumc preview SCORE``: will the real arm play it?  The closed loop on a model of the arm.

Compiles SCORE, simulates the position loop tracking the stream on the
plant (``--plant FILE``, default the shipped RDP plant) and reports per note
whether the tracked stick struck, how late and how hard.  A kit score is
previewed arm by arm, each arm's stream on its own loop (its controller's
plant, its stick, the head of each note's drum, its own table of a per-arm
``--gains`` file), and reported per arm; with several arms the files are
``NAME.ARM.tracked.csv`` and ``NAME.ARM.preview.png``.
See docs/preview.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..compiler import Compilation, compile_score
from ..ensemble import ArmCompilation, KitCompilation
from ..errors import ParameterError
from ..limits import flag
from ..outputs import staged_files, writable_folder
from ..preview import files
from ..preview.loop import arm_for
from ..preview.plant import FIELDS, Plant, default_plant_path, load_plant
from ..preview.report import format_report
from ..preview.run import Preview, check_gains, preview, stick_of
from ..preview.schedule import Gains, GainTable, load_gain_file, load_gains
from ..render.arms import arm_file_name
from ..render.publish import score_name

OVERRIDES = {"torque_limit": "--torque-limit", "kp": "--kp", "ki": "--ki", "kd": "--kd"}


def add_plant_arguments(parser) -> None:
    """The options ``preview`` and ``tune`` share: the plant and its common knobs."""
    parser.add_argument("file", metavar="SCORE", help="score file (.drum)")
    parser.add_argument(
        "--plant",
        metavar="FILE",
        help="plant file (TOML; default: the one the orchestra's controller names with "
        f"plant=, else the shipped {default_plant_path().name})",
    )
    parser.add_argument(
        "--torque-limit",
        type=flag(float, -1e6, 1e6, "N·m"),
        metavar="NM",
        help="the motor's peak torque, N·m (overrides [motor] torque_limit_nm)",
    )
    for name, unit in (("kp", "N·m/rad"), ("ki", "N·m/(rad·s)"), ("kd", "N·m·s/rad")):
        kind = flag(float, -1e9, 1e9, unit)  # finite; the plant's own ranges then apply
        parser.add_argument(f"--{name}", type=kind, metavar="K", help=f"PID {name}, {unit}")
    parser.add_argument(
        "--feedforward",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="add the stream's own torque (J·α + friction + gravity) to the PID's "
        "(overrides [pid] feedforward)",
    )


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "preview",
        help="simulate the arm's position loop on a score: which notes it misses, how late",
        description="Compile SCORE and simulate the arm's position loop (PID, torque limit, "
        "encoder, friction, gravity, the drumhead as a contact) tracking the stream at the "
        "loop rate. Reports per note whether the tracked stick struck its first impact, the "
        "lag and the speed ratio, and the tracking error and saturation in sum. Exit 0 with "
        "a report; with --strict, 2 if any note is missed or the loop is unstable. A kit "
        "score is previewed arm by arm, each on its own loop over its own drums.",
    )
    add_plant_arguments(parser)
    parser.add_argument(
        "--gains",
        metavar="FILE",
        help="per-stroke gain table (drumc tune); on a kit, each arm takes its own [arm.NAME] "
        "table (or a single table, every arm alike)",
    )
    parser.add_argument(
        "--lead",
        action="store_true",
        help="shift each note earlier by the lag a first run measures, and report the result",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        help="write NAME.tracked.csv and NAME.preview.png here (a kit: NAME.ARM.*)",
    )
    parser.add_argument(
        "--strict", action="store_true", help="exit 2 if any note is missed or the loop diverges"
    )
    parser.set_defaults(run=run)


def prepared(
    args, compilation: Compilation | ArmCompilation, table: GainTable | None = None
) -> tuple:
    """(plant with the flags applied, arm, gain table or None) for one stream, all checked:
    ``table`` is the stream's gain table (a kit arm's own), if any."""
    plant_path = plant_file(args.plant, compilation)
    plant = load_plant(plant_path)
    stick, restitution = stick_of(compilation)
    arm = arm_for(plant, stick, compilation.stream.head, restitution)
    check_gains(plant, arm, table, plant_path)
    plant = apply_overrides(plant, args)
    arm = arm_for(plant, stick, compilation.stream.head, restitution)
    if table is not None:
        table = _override_default(table, args)
    return plant, arm, table


def plant_file(given: str | None, compilation) -> str:
    """--plant, else the plant the orchestra's controller names, else the shipped RDP plant."""
    return given or compilation.stream.controller.plant or str(default_plant_path())


def apply_overrides(plant: Plant, args) -> Plant:
    """The plant with --torque-limit, --kp, --ki, --kd and --feedforward applied."""
    fields = {f.attr: f for f in FIELDS}
    changes: dict[str, Any] = {}  # Plant fields by name
    for attr, option in OVERRIDES.items():
        value = getattr(args, attr, None)
        if value is None:
            continue
        problem = fields[attr].check(value)
        if problem:
            raise ParameterError(f"{option} {problem}")
        changes[attr] = float(value)
    if args.feedforward is not None:
        changes["feedforward"] = args.feedforward
    return replace(plant, **changes)


def _override_default(table: GainTable, args) -> GainTable:
    given = {k: getattr(args, k) for k in ("kp", "ki", "kd") if getattr(args, k) is not None}
    if not given:
        return table
    default = Gains(**{k: given.get(k, getattr(table.default, k)) for k in ("kp", "ki", "kd")})
    return replace(table, default=default)


def run(args) -> int:
    if args.output:
        writable_folder(args.output)
    compilation = compile_score(args.file)
    if isinstance(compilation, KitCompilation):
        return run_kit(args, compilation)
    table = load_gains(args.gains) if args.gains else None
    plant, arm, table = prepared(args, compilation, table)
    result = preview(compilation, plant, table, lead=args.lead, arm=arm)
    if args.output:
        write_outputs({score_name(args.file): result}, Path(args.output))
    if args.json:
        print(json.dumps(plain(result.as_dict()), indent=2, allow_nan=False))
    else:
        print(format_report(result.stream.name, result.notes, result.summary, args.file))
    return verdict(result, args.strict)


def run_kit(args, kit: KitCompilation) -> int:
    """Every arm previewed on its own loop (with its own gain table); one report per arm,
    files per arm."""
    tables = load_gain_file(args.gains).for_kit(list(kit.arms)) if args.gains else {}
    results = {}
    for name, arm_compilation in kit.arms.items():
        plant, arm, table = prepared(args, arm_compilation, tables.get(name))
        results[name] = preview(arm_compilation, plant, table, lead=args.lead, arm=arm)
    assert kit.program.kit is not None
    several = kit.program.kit.several
    if args.output:
        stem = score_name(args.file)
        named = {arm_file_name(stem, n, "", several): r for n, r in results.items()}
        write_outputs(named, Path(args.output))
    if args.json:
        arms = {n: r.as_dict() for n, r in results.items()}
        print(json.dumps(plain({"arms": arms}), indent=2, allow_nan=False))
    else:
        reports = [
            format_report(f"{r.stream.name} arm {n}", r.notes, r.summary, args.file)
            for n, r in results.items()
        ]
        print("\n".join(reports))
    return max(verdict(r, args.strict, f"arm {n}: ") for n, r in results.items())


def verdict(result: Preview, strict: bool, arm: str = "") -> int:
    s = result.summary
    if not strict or (not s["unstable"] and not s["misses"]):
        return 0
    why = "the loop is unstable" if s["unstable"] else f"{s['misses']} note(s) missed"
    print(f"drumc: preview --strict: {arm}{why}", file=sys.stderr)
    return 2


def write_outputs(results: dict[str, Preview], folder: Path) -> list[Path]:
    """STEM.tracked.csv and, with matplotlib, STEM.preview.png per run, all or nothing."""
    targets = []
    plot = files.have_matplotlib()
    with staged_files(folder) as stage:
        for stem, result in results.items():
            targets.append(folder / f"{stem}.tracked.csv")
            files.write_tracked_csv(result, stage(targets[-1]))
            if plot:
                targets.append(folder / f"{stem}.preview.png")
                files.write_plot(result, stage(targets[-1]))
    if not plot:
        print(f"drumc: note: no plot: it needs matplotlib ({files.PLOT_INSTALL})", file=sys.stderr)
    for target in targets:
        print(f"wrote {target}", file=sys.stderr)
    return targets


def plain(value):
    """``value`` for JSON: numpy scalars as Python numbers, non-finite floats as null."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    value = value.item() if hasattr(value, "item") else value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
