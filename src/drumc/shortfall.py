"""Musical diagnostics for the moves ``drumc.assemble`` cannot make.

When no cut of the note before (``drumc.tails``) leaves the stick time to reach
the next stroke's start, the error says it as a composer would read it: which
note, at which bar:beat (seconds in free time), what the stick must do, how
many ms are missing, and what would fix it.  The figures are the assembler's
own: the shortest move that fits from the earliest point the note before may
be cut (right after its anchor impact), against the samples left from there.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import SourceError
from .limits import ANGLE_ROUNDOFF
from .tails import MAX_MOVE_S, earliest_cut, shortest_join

if TYPE_CHECKING:
    from .assemble import _Builder
    from .items import Item

HEAD_NEAR = 1e-3  # rad: a stick this close to the drumhead is "on the head" in a message


def _line(item: Item) -> str:
    return f" (line {item.span.line})" if item.span is not None else ""


def _ms(b: _Builder, samples: float) -> str:
    return f"{samples * 1000 / b.rate:.0f} ms"


def _where(b: _Builder, angle: float) -> str:
    return "the head" if abs(angle - b.env.low) < HEAD_NEAR else f"{angle:.3f} rad"


def _limits(b: _Builder) -> str:
    c = b.controller
    return f"max_speed {c.max_speed:g} rad/s, max_accel {c.max_accel:g} rad/s²"


def _beyond(b: _Builder, angle: float) -> str | None:
    """Why no move can end at ``angle``, if it lies outside the envelope (the safety
    check's words), else None."""
    low, c = b.env.low, b.controller
    if angle < low - ANGLE_ROUNDOFF:
        what = "the joint limit min_angle" if low == c.min_angle else "the drumhead"
        return f"below {what} at {low:.4f} rad"
    if angle > b.env.high + ANGLE_ROUNDOFF:
        return f"above the joint limit max_angle {b.env.high:.4f} rad"
    return None


def _before(b: _Builder, item: Item) -> tuple[np.ndarray, int, str, str]:
    """(the samples the move would start after, samples free, whence, fix) for ``item``:
    from the earliest cut of the note before, or from its end if no move leaves its flight."""
    t, prev, rest = b.program.time_text, b.pending, b.rest
    if prev is not None and prev.phrase is not None and not prev.ring:
        result = prev.phrase.result
        j = earliest_cut(result.impact_times * b.rate, prev.keep, len(result.angles))
        if shortest_join(result.angles[max(0, j - 3) : j], item.angles[:3], b.env) is None:
            j = len(result.angles)
        whence = f"'{prev.label}' at {t(prev.position)}{_line(prev)}, which must hit first,"
        fix = f", play '{prev.label}' that much earlier"
        return result.angles[max(0, j - 3) : j], item.start - (prev.start + j), whence, fix
    if prev is not None:
        whence = f"'{prev.label}' at {t(prev.position)}{_line(prev)}, which rings until "
        whence += f"{t(prev.stop / b.rate)},"
        fix = f", let '{prev.label}' be cut short (drop its ring, or write tails cut)"
        return prev.angles[-3:], item.start - prev.stop, whence, fix
    free = item.start - max(b.free_from, b.pos)
    if rest is not None:
        whence = f"the rest at {t(rest.position)}{_line(rest)}"
        return np.full(3, b.angle), free, whence, ", start the rest earlier"
    return np.full(3, b.angle), free, "the start of the stream", ""


def short_of_time(b: _Builder, item: Item) -> SourceError:
    """The note ``item`` cannot be prepared in time: by how much, and what to change."""
    t = b.program.time_text
    beyond = _beyond(b, item.first)
    if beyond is not None:
        return SourceError(
            f"'{item.label}' at {t(item.position)} starts at {item.first:.3f} rad, {beyond}: "
            "no move can take the stick there",
            item.span,
            hint="start it within the drumhead and the joint limits (theta0=, range=)",
        )
    before, free, whence, fix = _before(b, item)
    after = item.angles[:3]
    steps = shortest_join(before, after, b.env)
    start = float(before[-1])
    verb = "rise" if item.first > start else "move"
    if steps is None:
        return SourceError(
            f"'{item.label}' at {t(item.position)}: no move within the controller's limits "
            f"({_limits(b)}) takes the stick from {_where(b, start)} to its start at "
            f"{item.first:.3f} rad, even in {MAX_MOVE_S:g} s",
            item.span,
            hint="start it elsewhere (theta0=, range=) or check the controller's limits",
        )
    short = max(1, steps - 1 - free)
    return SourceError(
        f"'{item.label}' at {t(item.position)} needs {_ms(b, steps - 1)} to {verb} from "
        f"{_where(b, start)} to its start at {item.first:.3f} rad ({_limits(b)}), but "
        f"{whence} leaves {_ms(b, max(free, 0))}: {_ms(b, short)} short",
        item.span,
        hint=f"place it at {t(item.position + short / b.rate)} or later{fix}, "
        f"or start it lower (a smaller theta0=, or a softer stroke)",
    )


def rest_cuts_in(b: _Builder, prev: Item, item: Item) -> SourceError:
    """A rest begins where the note before it may not give way."""
    t = b.program.time_text
    note = f"'{prev.label}' at {t(prev.position)}{_line(prev)}"
    if prev.ring:
        return SourceError(
            f"the rest at {t(item.position)} begins while {note} still rings (until "
            f"{t(prev.stop / b.rate)})",
            item.span,
            hint=f"start the rest at {t(prev.stop / b.rate)} or later, or drop the note's ring",
        )
    hit = (prev.start + prev.keep) / b.rate
    if item.start - prev.start < prev.keep + 3:
        return SourceError(
            f"the rest at {t(item.position)} begins before {note} has hit (at {t(hit)})",
            item.span,
            hint=f"start the rest after {t(hit)}, or place the note earlier",
        )
    return SourceError(
        f"no move within the controller's limits ({_limits(b)}) takes the stick from "
        f"{note}'s bounce to the rest's angle {item.first:.3f} rad within the rest's "
        f"{_ms(b, item.stop - item.start)}",
        item.span,
        hint="make the rest longer, or give it an angle nearer the drumhead",
    )


def rest_too_short(b: _Builder, item: Item, need: int | None) -> SourceError:
    """The move into a rest does not fit in it."""
    t = b.program.time_text
    beyond = _beyond(b, item.first)
    if beyond is not None:
        return SourceError(
            f"the rest at {t(item.position)} holds the stick at {item.first:.3f} rad, {beyond}",
            item.span,
            hint="give it an angle within the drumhead and the joint limits",
        )
    start = max(b.pos, item.start)
    room = item.stop - start
    took = "cannot be made" if need is None else f"takes {_ms(b, need - 1)}"
    until = "" if need is None else f"make it last until {t((start + need) / b.rate)} or later, or "
    return SourceError(
        f"the rest at {t(item.position)} leaves {_ms(b, max(room, 0))} to move the stick "
        f"from {_where(b, b.angle)} to its angle {item.first:.3f} rad, and that move {took} "
        f"within the controller's limits ({_limits(b)})",
        item.span,
        hint=f"{until}give it an angle nearer {b.angle:.3f} rad",
    )
