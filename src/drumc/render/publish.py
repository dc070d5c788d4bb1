"""A build's outputs, all or nothing: choose the renderers, stage their files, publish.

Outputs are ``DIR/NAME<suffix>`` with NAME the score's file name without
``.drum``.  Every chosen renderer writes to a temporary file in DIR; a
``last`` renderer (the manifest) then writes from the staged bytes of the
others, and all are renamed into place only when all have succeeded, so a
failed build leaves earlier outputs byte-identical.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import sys
import textwrap
from collections.abc import Iterable
from pathlib import Path

from .. import forks
from ..errors import ParameterError, did_you_mean
from ..outputs import staged_files
from ..sources import trim_heap
from ..stream import MotorStream
from . import BROKEN, Options, Renderer, load_all

# Optional extras with outputs, and the module each needs.
EXTRA_MODULES = {"plot": "matplotlib", "ros": "rosbags", "notation": "music21"}


def extra_available(extra: str) -> bool:
    module = EXTRA_MODULES.get(extra)
    return module is None or importlib.util.find_spec(module) is not None


def select(
    only: Iterable[str] | None, skip: Iterable[str] = ()
) -> tuple[list[Renderer], list[Renderer]]:
    """(chosen, missing): the renderers named in ``only`` (default: all) minus ``skip``,
    in registry order, and the ones left out because their extra is not installed.

    Only the default selection leaves out a renderer whose extra is missing; one
    named in ``only`` is kept (and says how to install its extra if it fails).
    Unknown names in ``only`` are errors.
    """
    renderers = load_all()
    names = list(renderers) if only is None else list(only)
    for name in names:
        if name not in renderers:
            why = f" ({BROKEN[name]})" if name in BROKEN else ""
            hint = did_you_mean(name, renderers, list_all=True)
            raise ParameterError(f"--only: unknown output {name!r}{why}", hint=hint)
    chosen = [renderers[n] for n in names if n not in set(skip)]
    missing = []
    if only is None:
        missing = [r for r in chosen if r.extra is not None and not extra_available(r.extra)]
    return [r for r in chosen if r not in missing], missing


def option_keys() -> list[str]:
    """Every option key some renderer reads, sorted."""
    return sorted({key for r in load_all().values() for key in r.options})


def options_help(width: int = 78) -> str:
    """The option keys each renderer reads, for ``--set`` in ``drumc build --help``."""
    lines = ["renderer options for --set:"]
    for r in load_all().values():
        if r.options:
            text = f"{r.name}: {', '.join(r.options)}"
            lines += textwrap.wrap(text, width, initial_indent="  ", subsequent_indent="    ")
    return "\n".join(lines)


def parse_settings(items: Iterable[str]) -> Options:
    """``KEY=VALUE`` strings (``--set``) as options: true/false, int, float, else text.

    A key no renderer reads is an error naming the closest known keys.
    """
    known = option_keys()
    options: Options = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"--set expects KEY=VALUE, got {item!r}")
        if key not in known:
            hint = did_you_mean(key, known, list_all=True)
            raise ParameterError(f"--set: no renderer reads {key!r}", hint=hint)
        options[key] = _parse_value(value.strip())
    return options


def _parse_value(text: str) -> bool | int | float | str:
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        with contextlib.suppress(ValueError):
            return kind(text)
    return text


def score_name(path: str) -> str:
    """NAME of a score's outputs: its file name without ``.drum`` (or its last suffix)."""
    name = Path(path).name
    return name[: -len(".drum")] if name.endswith(".drum") else Path(name).stem


# Streams up to this many samples (10 minutes at 1 kHz) render their outputs in
# parallel (drumc.forks); longer ones one after another, so that a long build's
# memory is one output's, not the sum of several.
PARALLEL_MAX_SAMPLES = 600_000


# The outputs that take longest to render for a short piece, longest first: CPU
# seconds of each in a forked child for Alive (bench/coldstart.py --writers):
# plot 0.68, notation 0.47, trajectory, csv and audio 0.17 each, rosbag 0.12;
# every other output takes under 0.07 s and follows in registry order.
LONGEST_FIRST = ("plot", "notation", "trajectory", "csv", "audio", "rosbag")


def run_jobs(jobs: list, in_turn: bool) -> list:
    """The writers' results, in order: side by side (``drumc.forks``), or for a long
    stream one after another, each followed by ``trim_heap`` so that the next writer's
    peak does not stack on what this one freed (a 4-hour build: 195 → 175 MB)."""
    if not in_turn:
        return forks.run(jobs)
    results = []
    for job in jobs:
        results.append(job())
        trim_heap()
    return results


def _rank(name: str) -> int:
    return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)


def _render(r: Renderer, stream: MotorStream, path: str, options: Options) -> None:
    if options.get("progress"):
        print(f"drumc: rendering {r.name} ...", file=sys.stderr)
    r.write(stream, path, options)


def write_all(
    stream: MotorStream,
    renderers: list[Renderer],
    folder: Path,
    name: str,
    options: Options,
    sources: tuple[str, ...] = (),
) -> list[Path]:
    """Render each renderer's file to a temporary file in ``folder``, then rename all into place.

    The ``last`` renderers (the manifest) are written after the others, from
    their staged files and the ``sources`` (``Program.sources``), and published
    with them.  Returns the targets in the order written.
    """
    targets = []
    staged: dict[str, Path] = {}
    with staged_files(folder) as stage:
        jobs = []
        for r in [r for r in renderers if not r.last]:
            target = folder / f"{name}{r.suffix}"
            staged[target.name] = stage(target)
            job = functools.partial(_render, r, stream, str(staged[target.name]), options)
            jobs.append((_rank(r.name), job))
            targets.append(target)
        # A short piece's outputs are mostly fixed costs (matplotlib's and music21's
        # imports): render them side by side, the longest first, so the short ones
        # fill the other core around them.  A long one stays in order, one output in
        # memory at a time.
        in_turn = stream.length > PARALLEL_MAX_SAMPLES
        ordered = jobs if in_turn else sorted(jobs, key=lambda j: j[0])
        run_jobs([job for _, job in ordered], in_turn)
        for r in [r for r in renderers if r.last]:
            target = folder / f"{name}{r.suffix}"
            r.write(stream, str(stage(target)), {**options, "staged": staged, "sources": sources})
            targets.append(target)
    return targets
