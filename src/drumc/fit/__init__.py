"""Learning strokes from recordings: onset detection and a least-squares fit of the
bounce model (``drumc fit``; docs/fit.md).

Stages, each a plain function:

    read_recording → detect_onsets → one_stroke → fit_onsets → report
    (recording.py)   (onsets.py)     (onsets.py)  (model.py)   (report.py)
"""

from __future__ import annotations

from ..errors import DrumcError


class RecordingError(DrumcError):
    """A recording that cannot be used: unreadable, empty, clipped, no or several strokes."""


class FitError(DrumcError):
    """The least-squares fit did not converge (the message gives its best residual)."""
