"""The notation output opens in MuseScore: MuseScore 3's command-line converter reads
each file (as a composer's File > Open does) and writes its own score, which holds
the same bars, notes, rests, meters and tempo marks.  Skipped where MuseScore is not
installed (Debian: ``apt-get install musescore3``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from drumc.frontend import load_program
from drumc.render.notation import musicxml

pytest.importorskip("music21", reason="the notation output needs the 'notation' extra")
MSCORE = shutil.which("mscore3") or shutil.which("musescore3") or shutil.which("mscore")
pytestmark = pytest.mark.skipif(MSCORE is None, reason="MuseScore is not installed")

ROOT = Path(__file__).resolve().parent.parent
SCORES = [
    ROOT / "scores" / "alive.drum",
    ROOT / "scores" / "examples" / "kit.drum",
    ROOT / "scores" / "examples" / "rudiments.drum",
    ROOT / "scores" / "examples" / "tempo_ramp.drum",
    ROOT / "scores" / "examples" / "ornaments.drum",
]


def _ours(root: ET.Element) -> dict:
    notes = list(root.iter("note"))
    return {
        "bars": len(root.findall("./part/measure")),
        "notes": sum(n.find("rest") is None for n in notes),
        "rests": sum(n.find("rest") is not None for n in notes),
        "meters": [(t.findtext("beats"), t.findtext("beat-type")) for t in root.iter("time")],
        "tempos": [round(float(s.get("tempo")), 2) for s in root.iter("sound") if s.get("tempo")],
    }


def _musescores(root: ET.Element) -> dict:
    staff = root.find("./Score/Staff")
    assert staff is not None
    return {
        "bars": len(staff.findall("Measure")),
        "notes": len(list(staff.iter("Note"))),
        "rests": len(list(staff.iter("Rest"))),
        "meters": [(t.findtext("sigN"), t.findtext("sigD")) for t in staff.iter("TimeSig")],
        # MuseScore keeps a tempo in quarter notes per second.
        "tempos": [round(60 * float(t.findtext("tempo")), 2) for t in staff.iter("Tempo")],
    }


@pytest.mark.parametrize("score", SCORES, ids=lambda p: p.stem)
def test_musescore_reads_the_notation_with_every_bar_note_meter_and_tempo(tmp_path, score):
    xml = tmp_path / f"{score.stem}.musicxml"
    xml.write_bytes(musicxml(load_program(score)))
    converted = tmp_path / f"{score.stem}.mscx"
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "XDG_RUNTIME_DIR": str(tmp_path)}
    assert MSCORE is not None
    run = subprocess.run(
        [MSCORE, "-o", str(converted), str(xml)], env=env, capture_output=True, timeout=120
    )
    assert run.returncode == 0, run.stderr.decode(errors="replace")
    ours, theirs = _ours(ET.parse(xml).getroot()), _musescores(ET.parse(converted).getroot())
    assert ours["notes"] > 0 and ours["meters"]
    assert theirs == ours
