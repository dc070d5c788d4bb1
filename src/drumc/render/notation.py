"""``NAME.musicxml``: the score as drum notation, a MusicXML percussion staff.

Written with music21 (the optional ``notation`` extra) from the layout of
``drumc.render.engraving``: one part on a percussion clef, unpitched notes at
the standard drum-set display positions (a kit) or on a one-line snare staff
(a single stick), the hands' sticking as text above the staff, dynamics,
hairpins, accents, grace notes, triplets, meters and tempo marks, so the file
opens in MuseScore and other notation programs.  The file is the same for the
same score (no date, fixed ids).
"""

from __future__ import annotations

import bisect
import re
from fractions import Fraction
from typing import IO

from ..errors import DrumcError, ParameterError
from ..kit import Kit
from ..program import Program
from ..stream import MotorStream
from . import register
from .engraving import Bar, Event, Hit, Layout, Mark, layout

INSTALL = "pip install 'drumc[notation]'"

# Display position (step and octave on a five-line percussion staff) and notehead
# of each General MIDI drum: the common drum-set legend (kick in the bottom
# space, snare in the third space, toms above and below it, cymbals above the
# staff with x heads).
GM_DISPLAY: dict[int, tuple[str, str]] = {
    35: ("F4", "normal"),  # acoustic bass drum
    36: ("F4", "normal"),  # bass drum
    37: ("C5", "x"),  # side stick
    38: ("C5", "normal"),  # acoustic snare
    40: ("C5", "normal"),  # electric snare
    41: ("G4", "normal"),  # low floor tom
    42: ("G5", "x"),  # closed hi-hat
    43: ("A4", "normal"),  # high floor tom
    44: ("D4", "x"),  # pedal hi-hat
    45: ("B4", "normal"),  # low tom
    46: ("G5", "circle-x"),  # open hi-hat
    47: ("D5", "normal"),  # low-mid tom
    48: ("E5", "normal"),  # hi-mid tom
    49: ("A5", "x"),  # crash 1
    50: ("E5", "normal"),  # high tom
    51: ("F5", "x"),  # ride 1
    52: ("B5", "x"),  # Chinese cymbal
    53: ("F5", "diamond"),  # ride bell
    55: ("B5", "x"),  # splash
    57: ("A5", "x"),  # crash 2
    59: ("F5", "x"),  # ride 2
}
# A drum whose note is not in the legend: placed by its voice.
VOICE_DISPLAY: dict[str, tuple[str, str]] = {
    "snare": ("C5", "normal"),
    "tom": ("E5", "normal"),
    "floor_tom": ("A4", "normal"),
    "kick": ("F4", "normal"),
    "hihat_closed": ("G5", "x"),
    "hihat_open": ("G5", "circle-x"),
    "ride": ("F5", "x"),
    "crash": ("A5", "x"),
}
ONE_LINE = ("E4", "normal")  # on a one-line staff the line is E4 (MusicXML's convention)
STEMS = ("up", "down")  # hands, feet


def display(drum: str, kit: Kit | None) -> tuple[str, str]:
    """(display step and octave, notehead) of ``drum``; a single stick: the one line."""
    if kit is None:
        return ONE_LINE
    sound = kit.sound(drum)
    return GM_DISPLAY.get(sound.note) or VOICE_DISPLAY.get(sound.voice, ("C5", "normal"))


def _music21():
    try:
        import music21
    except ImportError as error:
        if (error.name or "").partition(".")[0] == "music21":
            raise DrumcError(
                f"the notation output needs music21, which is not installed: {INSTALL}"
            ) from None
        raise DrumcError(f"music21 is installed but cannot be imported: {error}") from None
    return music21


def score(program: Program, drawn: Layout | None = None):
    """The program as a ``music21.stream.Score`` (one percussion part), beamed."""
    drawn = drawn or layout(program)
    return _score(_music21(), program, drawn, 0, len(drawn.bars), {})


def _score(m21, program: Program, drawn: Layout, lo: int, hi: int, meters: dict):
    """Bars ``lo`` .. ``hi`` of ``drawn`` (all of them: the whole piece) as a Score, with
    the directions whose beats fall in those bars.  ``meters``: per meter, a
    TimeSignature to beam by and the beams of each rhythm met in it (kept across
    chunks of bars)."""
    part = m21.stream.Part(id="P1")
    part.partName = "Drum set" if program.kit is not None else "Snare drum"
    inst = m21.instrument.UnpitchedPercussion()
    inst.instrumentName, inst.partId, inst.instrumentId = part.partName, "P1", "P1-I1"
    part.coreInsert(0, inst)
    notes: dict[Fraction, object] = {}  # absolute beat → first chord there, for hairpins
    measures = []
    meter, at = (drawn.bars[lo - 1].meter if lo else None), Fraction(0)
    for i in range(lo, hi):
        bar = drawn.bars[i]
        if bar.meter not in meters:
            meters[bar.meter] = (m21.meter.TimeSignature(f"{bar.meter[0]}/{bar.meter[1]}"), {})
        beaming = meters[bar.meter]
        m = _measure(m21, bar, i == 0, bar.meter != meter, drawn, program.kit, notes, beaming)
        # Bars are whole and in order: each starts where the one before ends.
        part.coreInsert(_quarter_length(at), m)
        measures.append(m)
        meter, at = bar.meter, at + bar.length
    part.coreElementsChanged()
    _directions(m21, part, measures, _marks_in(drawn, lo, hi), drawn.bars[lo:hi], notes)
    sc = m21.stream.Score(id="drumc")
    sc.insert(0, m21.metadata.Metadata(title=program.name, composer=""))
    sc.insert(0, part)
    return sc


def _marks_in(drawn: Layout, lo: int, hi: int) -> list[Mark]:
    """The marks written in bars lo .. hi: each in the bar that holds its beat (the
    first bar for a beat before it), none after the last bar."""
    bars = drawn.bars
    starts = [b.start for b in bars]
    end = bars[-1].start + bars[-1].length
    return [m for m in drawn.marks if m.beat < end and lo <= _bar_index(starts, m.beat) < hi]


def _measure(m21, bar: Bar, first: bool, new_meter: bool, drawn: Layout, kit, notes: dict, beaming):
    """One bar as a beamed Measure, built with music21's core calls: the layout's events
    are already in order and fill the bar, so nothing needs sorting or checking."""
    m = m21.stream.Measure(number=bar.number)
    if bar.number < 1:  # a free prelude's bar: not counted, so bar 1 stays bar 1
        m.showNumber = m21.stream.enums.ShowNumber.NEVER
    if new_meter:
        m.timeSignature = m21.meter.TimeSignature(f"{bar.meter[0]}/{bar.meter[1]}")
    if first:
        m.clef = m21.clef.PercussionClef()
        if drawn.one_line:
            m.insert(0, m21.layout.StaffLayout(staffLines=1))
    filled = [v for v in bar.voices if v]
    if not filled:
        m.append(m21.note.Rest(quarterLength=float(bar.length), fullMeasure=True))
        return m
    several = len(bar.voices) > 1
    for number, events in enumerate(bar.voices):
        if not events:
            continue
        target = m21.stream.Voice(id=str(number + 1)) if several else m
        played = []  # the voice's chords and rests, to beam
        for event in events:
            elements = _elements(m21, event, number, several, drawn, kit, bar.length)
            for element in elements:
                target.coreAppend(element)
            played.append(elements[-1])
            if event.hits:
                notes.setdefault(bar.start + event.offset, elements[-1])
        target.coreElementsChanged()
        _beam(m21, played, events, *beaming)
        m21.stream.makeNotation.makeTupletBrackets(target, inPlace=True)
        if several:
            m.insert(0, target)
    m.streamStatus.beams = True
    return m


def _beam(m21, played: list, events: tuple[Event, ...], ts, rhythms: dict) -> None:
    """Beams of one voice's chords and rests (``played``, of ``events``) by its meter
    ``ts``, as music21's makeBeams sets them (which looks the meter up through the whole
    score, bar after bar).  Its stem pass is left out: it only turns pitched notes, and a
    drum staff has none.  The beams follow from the rhythm alone (each value and whether
    it is a rest), so a rhythm met before in this meter (``rhythms``) takes copies of its
    beams."""
    if len(played) <= 1:
        return
    rhythm = tuple((bool(e.hits), e.length) for e in events)
    if rhythm not in rhythms:
        rhythms[rhythm] = ts.getBeams(played)
    for n, beams in zip(played, rhythms[rhythm], strict=True):
        n.beams = m21.beam.Beams()
        for b in beams.beamsList if beams is not None else ():
            n.beams.append(b.type, b.direction)  # numbered 1, 2, … as getBeams numbers them


def _elements(m21, event: Event, voice: int, several: bool, drawn: Layout, kit, bar) -> list:
    """The music21 objects of one event: graces, then the chord (or rest); ``bar``: the
    bar's length in quarters."""
    length = _quarter_length(event.length)
    if not event.hits:
        # Whether it rests the whole bar, said here: left to music21 ("auto"), the writer
        # looks the meter up through the score for every rest.
        return [m21.note.Rest(quarterLength=length, fullMeasure=event.length == bar)]
    out = [_grace(m21, hit, arm, kit) for hit in event.hits for arm in hit.graces]
    heads = [_unpitched(m21, hit, kit) for hit in event.hits]
    chord = heads[0] if len(heads) == 1 else m21.percussion.PercussionChord(heads)
    chord.quarterLength = length
    if several:
        chord.stemDirection = STEMS[voice]
    if any(hit.accent for hit in event.hits):
        chord.articulations.append(m21.articulations.Accent())
    if drawn.sticking and voice == 0 and event.sticking:
        text = m21.expressions.TextExpression(event.sticking)
        text.placement = "above"
        out.insert(0, text)
    return [*out, chord]


def _unpitched(m21, hit: Hit, kit):
    step, head = display(hit.drum, kit)
    n = m21.note.Unpitched(displayName=step)
    n.notehead = head
    return n


def _grace(m21, hit: Hit, arm, kit):
    n = _unpitched(m21, hit, kit)
    n.quarterLength = 0.25
    return n.getGrace(appoggiatura=False)


def _quarter_length(length: Fraction):
    return float(length) if length.denominator in (1, 2, 4, 8) else length


def _directions(
    m21, part, measures: list, marks: list[Mark], bars: tuple[Bar, ...], notes: dict
) -> None:
    """Tempo, dynamics, hairpins and words, each in the bar that holds its beat."""
    starts = [b.start for b in bars]
    for mark in marks:
        index = _bar_index(starts, mark.beat)
        measure, offset = measures[index], mark.beat - bars[index].start
        if mark.kind == "tempo":
            element = m21.tempo.MetronomeMark(
                text=mark.text or None, number=round(mark.bpm or 60, 2), referent="quarter"
            )
        elif mark.kind == "dynamic":
            element = m21.dynamics.Dynamic(mark.text)
        elif mark.kind == "words":
            element = m21.expressions.TextExpression(mark.text)
        else:
            _hairpin(m21, part, mark, notes)
            continue
        measure.insert(_quarter_length(offset), element)


def _bar_index(starts: list[Fraction], beat: Fraction) -> int:
    """The last bar starting at or before ``beat`` (the first bar for a beat before it)."""
    return max(0, bisect.bisect_right(starts, beat) - 1)


def _hairpin(m21, part, mark: Mark, notes: dict) -> None:
    """A crescendo or diminuendo from the first chord at or after its start to the
    last before its end; none if no chord lies there."""
    assert mark.until is not None
    inside = [beat for beat in sorted(notes) if mark.beat <= beat < mark.until]
    if not inside:
        return
    kind = m21.dynamics.Crescendo if mark.kind == "crescendo" else m21.dynamics.Diminuendo
    part.insert(0, kind(notes[inside[0]], notes[inside[-1]]))


def musicxml(program: Program) -> bytes:
    """The program as MusicXML bytes, without the encoding date (the same score gives
    the same bytes): the whole score at once (``write_musicxml`` writes the same bytes
    a few bars at a time)."""
    return _export(_music21(), score(program))


def _export(m21, sc) -> bytes:
    # The bars are already whole (every voice filled, every value a plain one) and
    # _score beamed them and bracketed their tuplets: music21's makeNotation would
    # copy the score and redo all of it.
    exporter = m21.musicxml.m21ToXml.GeneralObjectExporter(sc)
    exporter.makeNotation = False
    data = exporter.parse()
    return re.sub(rb"\s*<encoding-date>[^<]*</encoding-date>", b"", data)


# Bars exported at a time: a music21 score and its XML tree take some 7 KB per note,
# so a four-hour piece at once would hold ~100 MB; a chunk of bars holds a few.
CHUNK_BARS = 64
MEASURES = b"\n    <!--"  # the divider comment before each measure, inside the part
PART_END = b"\n  </part>"
DIVISIONS = re.compile(rb"\n        <divisions>\d+</divisions>")
EMPTY_ATTRIBUTES = re.compile(rb"\n      <attributes>\n      </attributes>")
WEDGE = re.compile(rb'(<wedge [^>]*number=")(\d+)"')
WEDGE_NUMBERS = 6  # music21 numbers hairpins 1..6 in turn (MusicXML's limit)


def write_musicxml(program: Program, handle: IO[bytes], bars: int = CHUNK_BARS) -> None:
    """The bytes of ``musicxml(program)``, made and written ``bars`` bars at a time.

    Each chunk is a score of its own: its bars, with their directions (a chunk
    never ends inside a hairpin).  Its header and the end of the part are the
    first chunk's; a later chunk's bars lose what music21 writes at a part's
    start (the divisions) and continue the hairpin numbering.
    """
    m21 = _music21()
    drawn = layout(program)
    edges = _chunk_edges(drawn, bars)
    meters: dict = {}
    wedges, tail = 0, b""
    for k, (lo, hi) in enumerate(zip(edges, edges[1:], strict=False)):
        sc = _score(m21, program, drawn, lo, hi, meters)
        count = len(sc.parts[0].spannerBundle.getByClass(m21.dynamics.DynamicWedge))
        data = _export(m21, sc)
        del sc
        start, end = data.index(MEASURES) + 1, data.rindex(PART_END) + 1
        if k == 0:
            handle.write(data[:start])
            tail = data[end:]
        handle.write(data[start:end] if k == 0 else _continued(data[start:end], wedges))
        wedges += count
    handle.write(tail)


def _chunk_edges(drawn: Layout, bars: int) -> list[int]:
    """Bar indices 0 = e0 < e1 < … = len(bars), about ``bars`` apart, none inside a hairpin."""
    inside = [(m.beat, m.until) for m in drawn.marks if m.until is not None]
    edges = [0]
    for i, bar in enumerate(drawn.bars):
        if i - edges[-1] >= bars and not any(b < bar.start < u for b, u in inside):
            edges.append(i)
    return [*edges, len(drawn.bars)]


def _continued(body: bytes, wedges: int) -> bytes:
    """A later chunk's bars as they read after ``wedges`` hairpins of the chunks before."""
    body = DIVISIONS.sub(b"", body, count=1)
    body = EMPTY_ATTRIBUTES.sub(b"", body, count=1)
    shift = wedges % WEDGE_NUMBERS

    def renumber(match: re.Match) -> bytes:
        number = (int(match[2]) - 1 + shift) % WEDGE_NUMBERS + 1
        return match[1] + str(number).encode() + b'"'

    return WEDGE.sub(renumber, body) if shift else body


@register(
    "notation",
    ".musicxml",
    "drum notation: MusicXML percussion staff for MuseScore (needs the notation extra)",
    extra="notation",
)
def write(stream: MotorStream, path: str, options: dict) -> None:
    program = options.get("program")
    if not isinstance(program, Program):
        raise ParameterError(
            "the notation output is written from the score, not the stream: "
            "pass the compiled Program as options['program'] (drumc build does)"
        )
    with open(path, "wb") as handle:
        write_musicxml(program, handle)
