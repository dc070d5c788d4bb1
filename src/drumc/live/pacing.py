"""Real-time pacing: send each chunk when it is due, on a monotonic clock.

``wait_until`` sleeps until ``SPIN_S`` before the deadline (the OS wakes a
sleeper late by up to a fraction of a millisecond), then spins on the clock
for the rest, so a send is late by microseconds, not by a scheduler tick.
The Unix time stamped in the frames is the monotonic deadline moved by one
offset taken at the start, so a step of the wall clock mid-stream (NTP)
cannot bunch or stretch the chunks.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

SPIN_S = 0.0015  # s before a deadline at which sleeping gives way to spinning
NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class Schedule:
    """Sample 0 is due at ``zero_ns`` on the monotonic clock; chunks go out
    ``lookahead_ns`` before their first sample is due."""

    zero_ns: int
    rate: int
    lookahead_ns: int
    unix_offset_ns: int  # Unix time − monotonic time, taken once

    def due_ns(self, sample: int) -> int:
        """Monotonic time at which ``sample`` is due."""
        return self.zero_ns + sample * NS // self.rate

    def send_ns(self, sample: int) -> int:
        return self.due_ns(sample) - self.lookahead_ns

    def unix_ns(self, sample: int) -> int:
        """Unix time (ns) at which ``sample`` is due: the frames' ``start_ns``."""
        return self.due_ns(sample) + self.unix_offset_ns


def schedule(rate: int, lookahead_s: float, setup_s: float = 0.05) -> Schedule:
    """Sample 0 due ``lookahead_s + setup_s`` from now (the first chunk is sent ``setup_s``
    from now, time enough to open the sinks)."""
    now = time.monotonic_ns()
    lookahead = round(lookahead_s * NS)
    offset = time.time_ns() - time.monotonic_ns()
    return Schedule(now + lookahead + round(setup_s * NS), rate, lookahead, offset)


def wait_until(deadline_ns: int) -> int:
    """Block until the monotonic clock reaches ``deadline_ns``; returns the time it read then."""
    remaining = deadline_ns - time.monotonic_ns()
    if remaining > SPIN_S * NS:
        time.sleep((remaining - SPIN_S * NS) / NS)
    while (now := time.monotonic_ns()) < deadline_ns:
        pass
    return now


REALTIME_PRIORITY = 10  # SCHED_FIFO priority of the sending thread: low among real-time ones


@contextlib.contextmanager
def realtime(wanted: bool = True) -> Iterator[bool]:
    """Run the calling thread under SCHED_FIFO if the OS allows it (yields whether it does).

    On a loaded machine a normal thread wakes from its sleep when the scheduler
    gets round to it, milliseconds late; a real-time one preempts the others.
    Best effort, like JACK: without the privilege it runs as before.
    """
    if not wanted or not hasattr(os, "sched_setscheduler"):
        yield False
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
    except OSError:
        yield False
        return
    try:
        yield True
    finally:
        os.sched_setscheduler(0, policy, param)


@dataclass(frozen=True, slots=True)
class Jitter:
    """How late each send was against its schedule, s."""

    p50: float
    p99: float
    worst: float
    sends: int

    def summary(self) -> str:
        return (
            f"send jitter p50 {self.p50 * 1e3:.3f} ms, p99 {self.p99 * 1e3:.3f} ms, "
            f"max {self.worst * 1e3:.3f} ms over {self.sends} sends"
        )


def jitter(late_ns: list[int]) -> Jitter:
    """Statistics of the lateness of every send (ns, >= 0)."""
    if not late_ns:
        return Jitter(0.0, 0.0, 0.0, 0)
    late = np.asarray(late_ns, dtype=float) / NS
    p50, p99 = np.percentile(late, [50, 99])
    return Jitter(float(p50), float(p99), float(late.max()), len(late))
