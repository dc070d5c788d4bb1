"""A kit build's outputs: stream-like files per arm, impact files for the whole kit.

With several arms, every output that carries a stream (angles, controller,
CSV, .mat, plot, ROS) is written once per arm as ``NAME.ARM<suffix>``; with
one arm, as ``NAME<suffix>``.  The impact outputs (``KIT_WIDE``: onsets,
MIDI, audio) are one file each for the whole kit, and the manifest lists
every arm's values and files.  All files are staged together and published
together (``drumc.outputs.staged_files``): a failed build writes nothing.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..ensemble import ArmCompilation, KitCompilation
from ..outputs import staged_files
from . import Options, Renderer
from .manifest import MANIFEST_VERSION, manifest, sha256, source_entries, to_json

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
) -> list[Path]:
    """Stage every arm's and the kit's files, the manifest last, then publish them all."""
    kit = compilation.program.kit
    assert kit is not None
    kit_options = {**options, "kit": kit}
    targets: list[Path] = []
    staged: dict[str, Path] = {}
    files: dict[str, list[str]] = {arm: [] for arm in compilation.arms}

    def render(r: Renderer, stream, file: str, opts: Options) -> None:
        if options.get("progress"):
            print(f"drumc: rendering {file} ...", file=sys.stderr)
        target = folder / file
        staged[file] = stage(target)
        r.write(stream, str(staged[file]), opts)
        targets.append(target)

    with staged_files(folder) as stage:
        for r in renderers:
            if r.last or r.name in KIT_WIDE:
                continue
            for arm, c in compilation.arms.items():
                file = arm_file_name(name, arm, r.suffix, kit.several)
                render(r, c.stream, file, {**kit_options, **arm_options(c)})
                files[arm].append(file)
        for r in renderers:
            if r.name in KIT_WIDE:
                render(r, compilation.stream, f"{name}{r.suffix}", kit_options)
        for r in renderers:
            if r.last:
                target = folder / f"{name}{r.suffix}"
                sources = compilation.program.sources
                stage(target).write_bytes(
                    to_json(kit_manifest(compilation, staged, files, sources))
                )
                targets.append(target)
    return targets


def kit_manifest(
    compilation: KitCompilation, outputs: dict[str, Path], files: dict[str, list[str]], sources
) -> dict:
    """The manifest of a kit build: per arm its values (as a single-arm manifest has them),
    the head angle of each of its drums and its files; the hashes of every output."""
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
        "outputs": {
            file: {"bytes": path.stat().st_size, "sha256": sha256(path)}
            for file, path in sorted(outputs.items())
        },
        "sources": source_entries(sources),
    }
