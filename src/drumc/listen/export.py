"""``drumc listen-test export``: a plan → participant folders, answer key and log.

Layout of the output folder::

    DIR/answer_key.csv        participant,trial,human,stroke_type,pair
    DIR/export_log.json       seed, plan checksum, level rule, every gain
    DIR/P01/trial01-A.wav …   the stimuli (names say only trial and position)
    DIR/P01/playlist.m3u      play order
    DIR/P01/trials.csv        trial,file_a,file_b
    DIR/P01/responses.csv     participant,trial,answer,confidence,similarity

The whole folder is built in a temporary sibling and renamed into place, so
a failed export leaves nothing behind and never half-replaces a previous one.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from .. import __version__
from ..errors import DrumcError
from ..limits import MAX_EXPORT_BYTES
from ..outputs import atomic_write, signals_held, temporary_folder
from .design import Design, make_design
from .plan import Plan, load_plan
from .responses import KEY_COLUMNS, RESPONSE_COLUMNS
from .stimuli import Stimulus, build_stimuli

WAV_SUBTYPE = "PCM_24"


@dataclass(frozen=True, slots=True)
class ExportSummary:
    out: Path
    participants: int
    pairs: int
    seed: int
    files: int
    notes: tuple[str, ...]


def export(plan_path: str | Path, out: str | Path, force: bool = False) -> ExportSummary:
    """Validate the plan, build every stimulus, then write the folder atomically."""
    out = Path(out)
    if out.exists() and not (out.is_dir() and (force or not any(out.iterdir()))):
        raise DrumcError(
            f"{out} exists and is not an empty folder",
            hint="pass --force to replace a previous export",
        )
    plan = load_plan(plan_path)
    stimuli = build_stimuli(plan)
    design = make_design(plan.participants, len(plan.pairs), plan.seed)
    encoded = {k: _wav_bytes(s, plan.sample_rate) for k, s in stimuli.items()}
    _check_size(plan, encoded)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = None
    try:
        with signals_held():  # created and noted at once: an interruption removes it
            stage = temporary_folder(out.parent.resolve(), out)
        files = _write_all(stage, plan, design, stimuli, encoded)
        _swap_into_place(stage, out)
    except BaseException:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        raise
    return ExportSummary(
        out, plan.participants, len(plan.pairs), design.seed, files, _notes(plan, stimuli)
    )


def _check_size(plan: Plan, encoded: dict[tuple[str, str], bytes]) -> None:
    """Refuse, before writing anything, an export larger than MAX_EXPORT_BYTES."""
    per_participant = sum(len(b) for b in encoded.values())
    total = per_participant * plan.participants
    if total > MAX_EXPORT_BYTES:
        raise DrumcError(
            f"the export would write {total / 1024**3:.1f} GB ({plan.participants} participants "
            f"× {per_participant / 1024**2:.1f} MB of stimuli), more than the "
            f"{MAX_EXPORT_BYTES / 1024**3:g} GB limit",
            hint="fewer participants or pairs, or a shorter duration",
        )


def _wav_bytes(stimulus: Stimulus, rate: int) -> bytes:
    buffer = io.BytesIO()
    sf.write(buffer, stimulus.audio, rate, subtype=WAV_SUBTYPE, format="WAV")
    return buffer.getvalue()


def _write_all(stage: Path, plan: Plan, design: Design, stimuli, encoded) -> int:
    key_rows, files = [], 2
    for p, participant in enumerate(design.participants):
        folder = stage / participant
        trials = []
        for t, (pair_index, human) in enumerate(design.trials(p), start=1):
            pair = plan.pairs[pair_index]
            names = {pos: f"trial{t:02d}-{pos}.wav" for pos in "AB"}
            robot = "B" if human == "A" else "A"
            for pos, side in ((human, "human"), (robot, "robot")):
                _write_bytes(folder / names[pos], encoded[pair.id, side])
            trials.append((t, names["A"], names["B"]))
            key_rows.append((participant, t, human, pair.stroke_type, pair.id))
        _write_participant(folder, participant, trials)
        files += 2 * len(trials) + 3
    _write_csv(stage / "answer_key.csv", (*KEY_COLUMNS, "pair"), key_rows)
    _write_log(stage / "export_log.json", plan, design, stimuli)
    return files


def _write_participant(folder: Path, participant: str, trials) -> None:
    with atomic_write(folder / "playlist.m3u", newline="\n") as m3u:
        m3u.write("#EXTM3U\n")
        for t, a, b in trials:
            m3u.write(f"#EXTINF:-1,Trial {t} A\n{a}\n#EXTINF:-1,Trial {t} B\n{b}\n")
    _write_csv(folder / "trials.csv", ("trial", "file_a", "file_b"), trials)
    _write_csv(
        folder / "responses.csv",
        RESPONSE_COLUMNS,
        [(participant, t, "", "", "") for t, _, _ in trials],
    )


def _write_bytes(path: Path, data: bytes) -> None:
    with atomic_write(path, "wb") as handle:
        handle.write(data)


def _write_csv(path: Path, header, rows) -> None:
    with atomic_write(path, newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)


def _write_log(path: Path, plan: Plan, design: Design, stimuli) -> None:
    log = {
        "drumc_version": __version__,
        "plan": str(plan.path.resolve()),
        "plan_sha256": hashlib.sha256(plan.path.read_bytes()).hexdigest(),
        "name": plan.name,
        "seed": design.seed,
        "participants": list(design.participants),
        "sample_rate": plan.sample_rate,
        "wav_subtype": WAV_SUBTYPE,
        "level": {
            "rule": plan.level.rule,
            "target_lufs": plan.level.target_lufs,
            "gain_db": plan.level.gain_db,
            "peak_dbfs": plan.level.peak_dbfs,
        },
        "human_at_A": design.human_at_a_counts(),
        "stimuli": [_stimulus_log(s, plan.sample_rate) for s in stimuli.values()],
    }
    with atomic_write(path) as handle:
        json.dump(log, handle, indent=2)
        handle.write("\n")


def _stimulus_log(s: Stimulus, rate: int) -> dict:
    peak = float(np.max(np.abs(s.audio)))
    return {
        "pair": s.pair,
        "side": s.side,
        "source": s.source,
        "gain_db": round(s.gain_db, 3),
        "loudness_lufs": None if s.loudness_lufs is None else round(s.loudness_lufs, 3),
        "peak_dbfs": round(20 * np.log10(peak), 3) if peak > 0 else None,
        "seconds": len(s.audio) / rate,
    }


def _swap_into_place(stage: Path, out: Path) -> None:
    if not out.exists():
        os.replace(stage, out)
        return
    old = temporary_folder(out.parent.resolve(), out)
    os.replace(out, old / out.name)
    os.replace(stage, out)
    shutil.rmtree(old, ignore_errors=True)


def _notes(plan: Plan, stimuli) -> tuple[str, ...]:
    notes = []
    if plan.participants % 2:
        notes.append(
            f"{plan.participants} participants is odd: in every pair the human "
            "is at A one time more (or less) often than at B"
        )
    rendered = [p.id for p in plan.pairs if p.robot.kind != "wav"]
    if rendered and stimuli[rendered[0], "robot"].audio.shape[1] > 1:
        notes.append(
            "drumc's renderings are mono, copied to every channel of the stereo "
            "recordings; a stereo image can give the answer away (prefer mono)"
        )
    for pair in plan.pairs:
        a, b = stimuli[pair.id, "human"].audio, stimuli[pair.id, "robot"].audio
        if len(a) != len(b):
            notes.append(
                f"pair {pair.id!r}: human {len(a) / plan.sample_rate:.2f} s, robot "
                f"{len(b) / plan.sample_rate:.2f} s; a length difference can give "
                "the answer away (set duration = S in the plan)"
            )
    return tuple(notes)
