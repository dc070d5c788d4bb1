"""The limits that stop absurd input before it costs memory or time.

Each is defined here once and imported wherever it is checked; the table in
lang/REFERENCE.md (§8, "Errors and limits") lists them for composers.
"""

from __future__ import annotations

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

MAX_NOTES = 1_000_000  # in a score, after expanding motifs and repeats
MAX_REPEAT = 100_000  # passes of one repeat

MIN_BPM, MAX_BPM = 1.0, 1000.0  # quarter notes per minute
MAX_NUMERATOR = 64  # beats in a bar

# Profile values: far beyond any musical stroke (the library's firmest grip is
# 189 m/s²), near where the integrator starts to crawl or blow up.
MAX_ACCEL = 1e4  # m/s², grip and gravity, either sign
MAX_STIFFNESS = 1e6  # oscillator k; the engine also needs it >= 0
MAX_DAMPING = 1e4  # oscillator d; likewise >= 0


def check_stretch(factor: float, what: str) -> float:
    """``factor`` if it is a number in [MIN_STRETCH, MAX_STRETCH], else a ParameterError."""
    if not (isinstance(factor, (int, float)) and math.isfinite(factor)):
        raise ParameterError(f"{what} must be a finite number, got {factor!r}")
    if not MIN_STRETCH <= factor <= MAX_STRETCH:
        raise ParameterError(
            f"{what} must be in [{MIN_STRETCH:g}, {MAX_STRETCH:g}], got {factor:g}"
        )
    return factor
