"""A kit build's outputs: stream-like files per arm, impact files for the whole kit.

With several arms, every output that carries a stream (angles, controller,
CSV, .mat, plot, ROS) is written once per arm as ``NAME.ARM<suffix>``; with
one arm, as ``NAME<suffix>``.  The impact outputs (``KIT_WIDE``: onsets,
MIDI, audio) are one file each for the whole kit, and the manifest lists
every arm's values and files.  All files are staged together and published
together (``drumc.outputs.staged_files``): a failed build writes nothing.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..ensemble import ArmCompilation, KitCompilation
from ..outputs import staged_files
from . import Options, Renderer
from .manifest import MANIFEST_VERSION, manifest, sha256, source_entries, to_json
from .publish import PARALLEL_MAX_SAMPLES, run_jobs

KIT_WIDE = ("onsets", "midi", "audio", "notation")  # one file for the whole kit


def arm_file_name(name: str, arm: str, suffix: str, several: bool) -> str:
    """``NAME.ARM<suffix>`` for one arm of several, else ``NAME<suffix>``."""
    return f"{name}.{arm}{suffix}" if several else f"{name}{suffix}"


def write_kit_outputs(
    compilation: KitCompilation,
    renderers: list[Renderer],
    folder: Path,
    name: str,
    options: Options,
    arm_options: Callable[[ArmCompilation], dict],
    keep: frozenset[str] = frozenset(),
) -> list[Path]:
    """Stage every arm's and the kit's files, the manifest last, then publish them all;
    the files written.  ``keep``: arms whose own files are already in ``folder`` as this
    compile would write them (``drumc build --watch``): left as they are, hashed there.

    Each renderer is one job that writes its file of every arm (what a renderer sets
    up, such as matplotlib's import, is paid once), and hashes what it wrote if a
    manifest is chosen; a short piece's jobs run side by side (``drumc.forks``), the
    slowest first."""
    kit = compilation.program.kit
    assert kit is not None
    kit_options = {**options, "kit": kit}
    hashed = any(r.last for r in renderers)
    targets: list[Path] = []
    staged: dict[str, Path] = {}
    files: dict[str, list[str]] = {arm: [] for arm in compilation.arms}
    kept: list[str] = []
    with staged_files(folder) as stage:
        ranked = []  # (rank, job); staged as before: the arms' files, then the kit's
        arm_first = sorted((r for r in renderers if not r.last), key=lambda r: r.name in KIT_WIDE)
        for r in arm_first:
            writes = []
            for arm, stream, opts in _items(compilation, r, kit_options, arm_options):
                file = (
                    f"{name}{r.suffix}"
                    if arm is None
                    else arm_file_name(name, arm, r.suffix, kit.several)
                )
                if arm in keep:
                    files[arm].append(file)
                    kept.append(file)
                    continue
                staged[file] = stage(folder / file)
                targets.append(folder / file)
                if arm is not None:
                    files[arm].append(file)
                writes.append((stream, file, opts))
            if writes:
                job = functools.partial(_render, r, writes, staged, hashed, options)
                ranked.append((_slowest_first(r), job))
        jobs = [job for _, job in sorted(ranked, key=lambda j: j[0])]
        in_turn = compilation.stream.length > PARALLEL_MAX_SAMPLES
        hashes = {k: v for done in run_jobs(jobs, in_turn) for k, v in done.items()}
        if hashed:
            for file in kept:
                path = folder / file
                hashes[file] = {"bytes": path.stat().st_size, "sha256": sha256(path)}
        for r in renderers:
            if r.last:
                target = folder / f"{name}{r.suffix}"
                sources = compilation.program.sources
                manifest_entry = kit_manifest(compilation, hashes, files, sources)
                stage(target).write_bytes(to_json(manifest_entry))
                targets.append(target)
    return targets


# Renderers by how long a kit's file takes (their order in the parallel jobs: the
# longest first, so the short ones fill the other core); others come after these.
SLOW = ("rosbag", "plot", "notation", "mat", "csv", "trajectory", "audio", "midi")


def _slowest_first(r: Renderer) -> int:
    return SLOW.index(r.name) if r.name in SLOW else len(SLOW)


def _items(compilation: KitCompilation, r: Renderer, kit_options: Options, arm_options):
    """(arm or None, stream, options) of each file ``r`` writes: the kit's one, or one
    per arm."""
    if r.name in KIT_WIDE:
        return [(None, compilation.stream, kit_options)]
    return [
        (arm, c.stream, {**kit_options, **arm_options(c), "arm": arm})
        for arm, c in compilation.arms.items()
    ]


def _render(
    r: Renderer, writes: list, staged: dict[str, Path], hashed: bool, options: Options
) -> dict[str, dict]:
    """Write ``r``'s files; their sizes and hashes for the manifest (if one is written)."""
    out = {}
    for stream, file, opts in writes:
        if options.get("progress"):
            print(f"drumc: rendering {file} ...", file=sys.stderr)
        r.write(stream, str(staged[file]), opts)
        if hashed:  # hashed here, on its core, while the file is still in the page cache
            out[file] = {"bytes": staged[file].stat().st_size, "sha256": sha256(staged[file])}
    return out


def kit_manifest(
    compilation: KitCompilation, hashes: dict[str, dict], files: dict[str, list[str]], sources
) -> dict:
    """The manifest of a kit build: per arm its values (as a single-arm manifest has them),
    the head angle of each of its drums and its files; ``hashes`` of every output (file →
    bytes and sha256)."""
    kit = compilation.program.kit
    assert kit is not None
    arms = {}
    for arm, c in compilation.arms.items():
        entry = manifest(c.stream, {})
        for key in ("manifest_version", "drumc_version", "name", "outputs", "sources"):
            entry.pop(key)
        entry["heads"] = {d: kit.head(arm, d) for d in kit.arms[arm].drums}
        entry["files"] = files[arm]
        arms[arm] = entry
    return {
        "manifest_version": MANIFEST_VERSION,
        "drumc_version": __version__,
        "name": compilation.program.name,
        "arms": arms,
        "drums": {
            d: {
                "voice": kit.sound(d).voice,
                "note": kit.sound(d).note,
                "restitution": kit.drums[d].restitution,
                "arms": list(kit.reaching(d)),
            }
            for d in kit.drums
        },
        "onsets": len(compilation.stream.onsets),
        "outputs": {file: hashes[file] for file in sorted(hashes)},
        "sources": source_entries(sources),
    }
