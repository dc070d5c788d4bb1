"""The limits that stop absurd input before it costs memory or time.

Each is defined here once and imported wherever it is checked; the table in
lang/REFERENCE.md (§8, "Errors and limits") lists them for composers.
"""

from __future__ import annotations

import argparse
import math

from .errors import ParameterError

# A stream, any event's start or end and any duration: longer is surely a
# mistake (four hours at 1 kHz are already ~0.1 GB of samples).
MAX_DURATION_S = 4 * 3600.0
MAX_ORIGIN_S = 3600.0  # bar 1 may start at most an hour into the stream

# One stroke: an hour at 1 kHz.  Longer is a typo, and would not fit in memory
# long before it became a real stroke.
MAX_LENGTH_SAMPLES = 3_600_000
MAX_RATE = 100_000  # Hz, of a stroke or a controller: the RDP runs at 1 kHz

# A note's time stretch: beyond these a stroke becomes a single sample or an
# hours-long crawl.
MIN_STRETCH = 0.001
MAX_STRETCH = 1000.0

# A source file (score, orchestra, plan, table): the 100k-note benchmark score is
# ~3 MB; a bigger file is a mistake, or a link to something that never ends.
MAX_SOURCE_BYTES = 64 * 1024 * 1024

# A listening test: far more listeners than any study (the thesis had 22); each
# gets a folder of stimuli, so the export's size is bounded too.
MAX_PARTICIPANTS = 1000
MAX_EXPORT_BYTES = 4 * 1024**3

# Motifs and repeats inside one another (the blocks of a source, or a chain of
# motifs that play motifs): the stages walk them recursively.
MAX_NESTING = 100

MAX_NOTES = 1_000_000  # in a score, after expanding motifs and repeats
MAX_REPEAT = 100_000  # passes of one repeat

MIN_BPM, MAX_BPM = 1.0, 1000.0  # quarter notes per minute
MIN_VELOCITY, MAX_VELOCITY = 1, 127  # a note's vel=, as in MIDI
MAX_SHIFT_S = 1.0  # a note's shift=: a grace note or a push/drag of the beat, not a position
# An ornament's bounces= (the hits from its main one on): a press roll has tens; each
# is one root find and one engine check in the design.
MAX_BOUNCES = 200
MIN_ACCENT, MAX_ACCENT = 1.0, 4.0  # the dynamics table's accent: past 4x (+12 dB) it is a level
MAX_NUMERATOR = 64  # beats in a bar

# Profile values: far beyond any musical stroke (the library's firmest grip is
# 189 m/s²), near where the integrator starts to crawl or blow up.
MAX_ACCEL = 1e4  # m/s², grip and gravity, either sign
MAX_STIFFNESS = 1e6  # oscillator k; the engine also needs it >= 0
MAX_DAMPING = 1e4  # oscillator d; likewise >= 0


# The validation layer.  Every number of a source passes ``check_number``
# twice: as written (at most MAX_DIGITS digits, a finite value), then as an SI
# quantity of its kind, within the kind's bound below: far beyond anything a
# stroke or a score means, well inside what the arithmetic after it survives.
# Fields with tighter ranges (stretch, rate, restitution, …) check those too.
# rad: an angle this close to the head (or a joint limit) is float round-off of
# it, not a dip below it: the engine's start-on-the-head test, assembly's lift
# onto the head and the safety check's tolerance all read this one value.
ANGLE_ROUNDOFF = 1e-9

MAX_DIGITS = 15  # digits in one number token (1e15 is already absurd everywhere)
KIND_BOUNDS = {  # kind → (bound on |value| in SI, its unit)
    "length": (100.0, "m"),
    "mass": (1000.0, "kg"),
    "angle": (100.0, "rad"),
    "speed": (1e4, "rad/s"),
    "angular_accel": (1e7, "rad/s²"),
    "accel": (1e6, "m/s²"),
    "time": (1e5, "s"),
    "frequency": (1e6, "Hz"),
    "fraction": (100.0, ""),
    "number": (1e12, ""),
    "beats": (1e6, "b"),
}
MAX_SEED = 2**63 - 1  # numpy's seed range
MIN_AUDIO_RATE, MAX_AUDIO_RATE = 8000, 384_000  # Hz: what WAV players and libsndfile take
MAX_GUESSER_RUNS = 10_000_000  # simulated experiments of the Welch test (50,000 by default)
MAX_REBUILDS = 1_000_000  # drumc build --watch --max-rebuilds: a test or script hook
MIN_PULSE_PERIOD_S = 1e-3  # a grip pulse train: one control tick; shorter is below the stream


def check_number(value: float, what: str, lo: float, hi: float, unit: str = "") -> float:
    """``value`` if it is finite and in [lo, hi]; else a ParameterError stating the range."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
        shown = f"{value:g}" if isinstance(value, float) else repr(value)[:40]
        space = " " if unit else ""
        raise ParameterError(
            f"{what} must be a finite number in [{lo:g}, {hi:g}]{space}{unit}, got {shown}"
        )
    return value


def flag(kind: type, lo: float, hi: float, unit: str = ""):
    """An argparse ``type=`` for a numeric flag: the validation layer for the command line."""

    def convert(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text[:40]!r}") from None
        try:
            return check_number(value, "the value", lo, hi, unit)
        except ParameterError as error:
            raise argparse.ArgumentTypeError(error.message) from None

    convert.__name__ = kind.__name__  # argparse names the type in its messages
    return convert


def check_kind(value: float, kind: str, what: str) -> float:
    """The validation layer's bound for a quantity of ``kind`` (``KIND_BOUNDS``)."""
    bound, unit = KIND_BOUNDS[kind]
    return check_number(value, what, -bound, bound, unit)


def check_stretch(factor: float, what: str) -> float:
    """``factor`` if it is a number in [MIN_STRETCH, MAX_STRETCH], else a ParameterError."""
    if not (isinstance(factor, (int, float)) and math.isfinite(factor)):
        raise ParameterError(f"{what} must be a finite number, got {factor!r}")
    if not MIN_STRETCH <= factor <= MAX_STRETCH:
        raise ParameterError(
            f"{what} must be in [{MIN_STRETCH:g}, {MAX_STRETCH:g}], got {factor:g}"
        )
    return factor
