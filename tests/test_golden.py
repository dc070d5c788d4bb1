"""Golden files: every example score's outputs pinned under tests/golden/<name>/.

Controller text and onsets are compared exactly, MIDI message by message
(read back with mido), audio by features with tolerances: per compiled onset,
the position where the rendered sound starts, its peak and its RMS.
Regenerate (and review the diff) with ``pytest --update-golden``.
"""

from __future__ import annotations

import json
from pathlib import Path

import mido
import numpy as np
import pytest
import soundfile

from drumc.compiler import compile_file_full
from drumc.render import load_all
from drumc.render.publish import write_all

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"
# Single-stick scores; the kit scores write per-arm files: tests/test_kit.py (kit.drum)
# and tests/test_rudiments.py (rudiments.drum).
SCORES = sorted(
    p for p in (ROOT / "scores" / "examples").glob("*.drum") if p.stem not in ("kit", "rudiments")
) + sorted((ROOT / "scores").glob("alive.drum"))
OPTIONS = {"seed": 0, "audio_rate": 44100, "audio_format": "PCM_16", "snares": True}
KINDS = ("controller", "onsets", "midi", "audio")

# Audio features: a window from just before each onset into its decay.
WINDOW_BEFORE_S, WINDOW_AFTER_S = 0.002, 0.030
ATTACK_FRACTION = 0.1  # the sound "starts" where it first reaches 10 % of the window's peak
ONSET_TOLERANCE_S = 0.0005
LEVEL_RTOL, LEVEL_ATOL = 0.02, 1e-4

_built: dict[str, dict[str, str]] = {}


def build(score: Path, folder: Path) -> dict[str, str]:
    """The golden text of each kind for ``score`` (built once per session)."""
    if score.stem not in _built:
        outputs = load_all()
        chosen = [outputs[k] for k in KINDS]
        stream = compile_file_full(score).stream
        paths = dict(
            zip(KINDS, write_all(stream, chosen, folder, score.stem, OPTIONS), strict=True)
        )
        _built[score.stem] = {
            "controller": paths["controller"].read_text(),
            "onsets": paths["onsets"].read_text(),
            "midi": midi_dump(paths["midi"]),
            "audio": json.dumps(audio_features(paths["audio"], stream.onsets), indent=1) + "\n",
        }
    return _built[score.stem]


def midi_dump(path: Path) -> str:
    """Every message of every track, in file order, with delta times in ticks."""
    midi = mido.MidiFile(path)
    lines = [f"type {midi.type} ticks_per_beat {midi.ticks_per_beat}"]
    for i, track in enumerate(midi.tracks):
        lines.append(f"track {i} {track.name!r}")
        lines.extend(str(msg) for msg in track)
    return "\n".join(lines) + "\n"


def audio_features(path: Path, onsets) -> dict:
    """Per-onset attack time, peak and RMS of the rendered WAV (mono mix)."""
    data, rate = soundfile.read(path, dtype="float64", always_2d=True)
    mono = data.mean(axis=1)
    features = []
    for onset in onsets:
        lo = max(0, int((onset.time - WINDOW_BEFORE_S) * rate))
        hi = min(len(mono), int((onset.time + WINDOW_AFTER_S) * rate) + 1)
        window = np.abs(mono[lo:hi])
        peak = float(window.max()) if window.size else 0.0
        start = lo + int(np.argmax(window >= ATTACK_FRACTION * peak)) if peak > 0 else lo
        features.append(
            {
                "time": round(onset.time, 9),
                "attack": round(start / rate, 6),
                "peak": round(peak, 6),
                "rms": round(float(np.sqrt(np.mean(window**2))) if window.size else 0.0, 6),
            }
        )
    return {"rate": rate, "frames": len(mono), "channels": data.shape[1], "onsets": features}


def golden_text(score: Path, kind: str, current: str, update: bool) -> str:
    path = GOLDEN / score.stem / f"{kind}.txt"
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(current)
    if not path.exists():
        pytest.fail(f"no golden {kind} for {score.name}: run `pytest --update-golden`, review it")
    return path.read_text()


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("score", SCORES, ids=lambda p: p.stem)
def test_golden(score, kind, tmp_path_factory, update_golden):
    current = build(score, tmp_path_factory.mktemp(score.stem))[kind]
    expected = golden_text(score, kind, current, update_golden)
    if kind != "audio":
        assert current == expected, f"{score.name}: {kind} differs from tests/golden"
        return
    got, want = json.loads(current), json.loads(expected)
    assert (got["rate"], got["frames"], got["channels"]) == (
        want["rate"],
        want["frames"],
        want["channels"],
    )
    assert len(got["onsets"]) == len(want["onsets"])
    for field, tol in (("time", 1e-9), ("attack", ONSET_TOLERANCE_S)):
        a = np.array([o[field] for o in got["onsets"]])
        b = np.array([o[field] for o in want["onsets"]])
        np.testing.assert_allclose(a, b, rtol=0, atol=tol, err_msg=f"{score.name} {field}")
    for field in ("peak", "rms"):
        a = np.array([o[field] for o in got["onsets"]])
        b = np.array([o[field] for o in want["onsets"]])
        np.testing.assert_allclose(a, b, rtol=LEVEL_RTOL, atol=LEVEL_ATOL, err_msg=field)


def test_every_example_has_golden_files():
    assert SCORES, "no example scores found"
    missing = [s.stem for s in SCORES if not (GOLDEN / s.stem).is_dir()]
    assert not missing, f"no golden folder for {missing}: run `pytest --update-golden`"


def _walk(statements):
    """Every statement, motif and repeat bodies included, depth first."""
    from drumc.lang import ast

    for s in statements:
        yield s
        if isinstance(s, (ast.Motif, ast.Repeat)):
            yield from _walk(s.body)


def test_alive_has_every_feature_the_issue_names():
    """Free time and bars/beats, tempo and meter changes, motifs, composed rests, carry."""
    from drumc.frontend import load_program
    from drumc.lang import ast
    from drumc.lang.parser import parse_score

    path = ROOT / "scores" / "alive.drum"
    tree = parse_score(path.read_text(encoding="utf-8"), "alive.drum")
    kinds = list(_walk(tree.statements))
    plays = [s for s in kinds if isinstance(s, ast.Play)]
    assert any(isinstance(s, ast.Motif) for s in kinds) and len(plays) >= 3
    play_args = {a.key for p in plays for a in p.args}
    assert {"stretch", "reverse"} <= play_args  # the motif transformed as a whole
    assert any(isinstance(s, ast.Repeat) for s in kinds)
    assert any(isinstance(s, ast.Note) and s.stroke is None for s in kinds)  # carry
    ramps = [s for s in kinds if isinstance(s, ast.Tempo) and s.ramp_to is not None]
    assert len(ramps) >= 2

    top = [s for s in tree.statements if isinstance(s, (ast.Note, ast.Rest, ast.Play))]
    metric = [i for i, s in enumerate(top) if s.position.kind == "barbeat"]
    assert metric  # bars and beats
    in_seconds = [
        i
        for i, s in enumerate(top)
        if s.position.offset is not None and s.position.offset.unit == "s"
    ]
    assert min(in_seconds) < metric[0] and max(in_seconds) > metric[-1]  # free before and after

    program = load_program(path)
    tm = program.tempo_map
    origin = float(tm.seconds(0.0))
    assert origin > 0 and any(n.start < origin for n in program.notes)  # the prelude
    bpms = [bpm for _, bpm in tm.tempo_events()]
    assert max(bpms) > bpms[0] and bpms[-1] < bpms[0]  # accelerando and ritardando
    assert len({(n, d) for _, n, d in tm.meter_events()}) >= 2
    rests = [s for s in top if isinstance(s, ast.Rest)]
    assert {r.position.kind == "barbeat" for r in rests} == {True, False}  # in both kinds of time
    assert len(program.rests) >= len(rests)
    assert any(r.angle != program.rest_angle for r in program.rests)  # the stick lifts
