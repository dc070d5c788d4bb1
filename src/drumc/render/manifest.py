"""``NAME.manifest.json``: what a host checks before it plays a build's files.

The rate, units, scaling and limits of the stream, its length, the sha256 of
every other output of the same build and of the source files it was
compiled from, so that a host can refuse a file played at the wrong rate,
scaled for another arm, corrupted, or built from another score.  Written
last by ``drumc build``, from the bytes of the files staged beside it.

Paths in it are never absolute (the manifest is byte-identical wherever the
score is built): outputs by file name, the score by its file name,
orchestras relative to the score's folder, or ``drumc:orchestra/NAME`` for
an orchestra shipped with drumc.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

from .. import __version__, memo
from ..resources import data_dir
from ..stream import MotorStream
from . import Options, register

MANIFEST_VERSION = 1  # bumped when a key changes meaning or goes away
HASH_BLOCK = 1 << 20
SHIPPED = "drumc:orchestra/"  # path prefix of the orchestras shipped with drumc
UNITS = {
    "time": "s",
    "duration": "s",
    "rate": "Hz",
    "angle": "rad",
    "velocity": "rad/s",
    "accel": "rad/s^2",
    "grip": "m/s^2",
    "command": "counts",
    "counts_per_rad": "counts/rad",
    "zero": "counts",
    "min_angle": "rad",
    "max_angle": "rad",
    "max_speed": "rad/s",
    "max_accel": "rad/s^2",
}


def sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes, read in blocks (once per file in a watch session)."""
    return memo.file_sha256(path, _sha256)


def _sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(HASH_BLOCK):
            digest.update(block)
    return digest.hexdigest()


def manifest(stream: MotorStream, outputs: dict[str, Path], sources=()) -> dict:
    """The manifest of a build as plain JSON data.

    outputs: final file name → path of the bytes to hash (the staged file);
    sources: the score path, then the orchestra files (``Program.sources``);
    names in angle brackets (a score given as text) are left out.
    """
    c = stream.controller
    return {
        "manifest_version": MANIFEST_VERSION,
        "drumc_version": __version__,
        "name": stream.name,
        "controller": c.name,
        "joint": c.name,
        "rate": c.rate,
        "samples": stream.length,
        "duration": stream.duration,
        "onsets": len(stream.onsets),
        "units": UNITS,
        "scaling": {
            "counts_per_rad": float(c.counts_per_rad),
            "zero": float(c.zero),
            "direction": int(c.direction),
            "integer": bool(c.integer),
        },
        "limits": {
            "min_angle": float(c.min_angle),
            "max_angle": float(c.max_angle),
            "max_speed": float(c.max_speed),
            "max_accel": float(c.max_accel),
        },
        # The floor and rebound an independent re-check needs (docs/outputs.md).
        "head": {
            "angle": float(stream.head) if math.isfinite(stream.head) else None,
            "restitution": _restitution(stream),
        },
        "outputs": {
            name: {"bytes": os.path.getsize(path), "sha256": sha256(path)}
            for name, path in sorted(outputs.items())
        },
        "sources": source_entries(sources),
    }


def _restitution(stream: MotorStream) -> float | None:
    """The head's c if every impact shares one (one drum), else None."""
    values = {o.restitution for o in stream.onsets}
    return float(values.pop()) if len(values) == 1 else None


def source_entries(sources) -> list[dict]:
    """``[{kind, path, sha256}]`` for the score (first) and each orchestra file, in order."""
    real = bool(sources) and not sources[0].startswith("<")
    folder = Path(sources[0]).resolve().parent if real else None
    entries = []
    for i, file in enumerate(sources):
        if file.startswith("<"):
            continue
        path = Path(file).resolve()
        entries.append(
            {
                "kind": "score" if i == 0 else "orchestra",
                "path": portable_path(path, folder),
                "sha256": sha256(path),
            }
        )
    return entries


def portable_path(path: Path, score_folder: Path | None) -> str:
    """``path`` as the manifest names it: shipped, else relative to the score's folder."""
    shipped = data_dir("orchestra").resolve()
    if path.is_relative_to(shipped):
        return SHIPPED + path.relative_to(shipped).as_posix()
    if score_folder is None:
        return path.name
    try:
        return Path(os.path.relpath(path, score_folder)).as_posix()
    except ValueError:  # another drive (Windows): no relative path exists
        return path.name


def to_json(data: dict) -> bytes:
    """Sorted keys, two-space indent, ASCII, trailing newline: the same data, the same bytes."""
    return (json.dumps(data, sort_keys=True, indent=2, allow_nan=False) + "\n").encode("ascii")


def write_manifest(path, stream: MotorStream, outputs: dict[str, Path], sources=()) -> None:
    """Write the manifest of ``outputs`` (file name → staged path) to ``path``."""
    Path(path).write_bytes(to_json(manifest(stream, outputs, sources)))


@register(
    "manifest",
    ".manifest.json",
    "rate, scaling, limits, sha256 of the other outputs and sources (JSON)",
    last=True,
)
def _write(stream: MotorStream, path: str, options: Options) -> None:
    write_manifest(path, stream, options.get("staged", {}), options.get("sources", ()))
