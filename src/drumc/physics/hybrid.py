"""Hybrid integration of a 1-DOF system against a one-sided contact (the drumhead).

The state is y = (position, velocity).  Free flight is integrated with scipy's
DOP853 stepper one step at a time; every step's dense output is probed at the
1 kHz sample times inside it plus a few interior points, so an impact is seen
even when a short bounce starts and ends inside one step.  An impact is the
first root of the gap on the dense output (brentq, ~1e-14 s), after which the
velocity is reflected, v → −c·v, and a fresh stepper starts from the contact.

Resting contact (the Zeno limit): when a rebound would be slower than
``rest_threshold`` the body stays on the contact with zero velocity for as
long as the contact acceleration presses it into the contact; the lift-off
time is located as the root of that acceleration.  Integration also restarts
at every profile breakpoint, so no step straddles a jump in the forcing.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..limits import ANGLE_ROUNDOFF

Rhs = Callable[[float, np.ndarray], np.ndarray]
RhsFactory = Callable[[float, float], Rhs]  # (segment start, segment end) -> f(t, y)
Condition = Callable  # (t, position, velocity) -> value; floats or arrays alike

RTOL = 1e-10  # relative tolerance of the stepper: impact times land well under 1 µs
ATOL = 1e-12
PROBES = 4  # interior probe points per step, besides the sample times it covers
LIFTOFF_PROBES = 17  # points per breakpoint segment when searching for a lift-off
ROOT_XTOL = 1e-14  # s, impact and lift-off times
MAX_IMPACTS = 100_000  # a runaway guard: a real stroke has tens of impacts
_FRACTIONS = np.linspace(0.0, 1.0, PROBES + 2)[1:]  # probe points within a step, end included


@dataclass(frozen=True, slots=True)
class Contact:
    """One-sided contact: ``side`` · (position − ``bound``) ≥ 0 always.

    side is +1 for a floor (the drumhead below the stick), −1 for a ceiling.
    """

    bound: float
    side: float
    restitution: float
    rest_threshold: float


class HybridIntegrator:
    """Integrates from (t0, y0), filling ``samples`` on the grid ``times``.

    ``run`` may be called repeatedly with increasing stop times; the integrator
    keeps its state (time, y, resting) between calls.
    """

    def __init__(
        self,
        make_rhs: RhsFactory,
        edges: list[float],
        contact: Contact,
        times: np.ndarray,
        y0: tuple[float, float],
    ):
        self.make_rhs = make_rhs
        self.edges = edges
        self.contact = contact
        self.times = times
        self.samples = np.full(len(times), np.nan)
        self.samples[0] = y0[0]
        self.next_sample = 1
        self.t = float(times[0])
        self.y = np.array(y0, dtype=float)
        self.resting = False
        self.impact_times: list[float] = []
        self.impact_speeds: list[float] = []
        self.rebound_speeds: list[float] = []

    def start_on_contact(self) -> None:
        """Start exactly on the contact: an impact at once if moving in, else resting."""
        if self.contact.side * self.y[1] < 0:
            self._impact(self.t, self.y)
        elif self.y[1] == 0:
            self.resting = True

    def gap(self, position):
        c = self.contact
        return c.side * (position - c.bound)

    def run(
        self,
        t_stop: float,
        stop_after_impacts: int | None = None,
        stop_at_rest: bool = False,
        stop_when: Condition | None = None,
    ) -> str:
        """Advance to ``t_stop``; return why it stopped: "time", "impacts", "rest" or "condition".

        ``stop_when(t, position, velocity)`` (scalars or equal-shape arrays) stops the
        run at its first root where it turns >= 0, located on the dense output.
        """
        while self.t < t_stop:
            if stop_when is not None and self._holds(stop_when):
                return "condition"
            if self.resting:
                if stop_at_rest:
                    return "rest"
                self._rest(t_stop)
                continue
            seg_end = min(self._next_edge(), t_stop)
            why = self._fly(seg_end, stop_when)
            if why == "condition":
                return why
            if why == "impact" and stop_after_impacts is not None:
                if len(self.impact_times) >= stop_after_impacts:
                    return "impacts"
        return "rest" if self.resting and stop_at_rest else "time"

    def restart(self, t: float, y: tuple[float, float]) -> None:
        """Go back to state ``y`` at an earlier time ``t``; later samples and impacts are redone."""
        keep = bisect_right(self.impact_times, t)
        del self.impact_times[keep:], self.impact_speeds[keep:], self.rebound_speeds[keep:]
        self.t = float(t)
        self.y = np.array(y, dtype=float)
        self.next_sample = int(np.searchsorted(self.times, t, side="right"))
        self.resting = self.y[1] == 0 and self.gap(self.y[0]) <= 0

    def _holds(self, condition: Condition) -> bool:
        return condition(self.t, float(self.y[0]), float(self.y[1])) >= 0

    def state(self) -> tuple[float, float, float]:
        """(t, position, velocity) now."""
        return self.t, float(self.y[0]), float(self.y[1])

    def _next_edge(self) -> float:
        i = bisect_right(self.edges, self.t)
        return self.edges[i] if i < len(self.edges) else np.inf

    def _fill(self, t_end: float, values) -> None:
        """Fill the samples up to ``t_end`` from ``values(times)`` (or a constant)."""
        stop = int(np.searchsorted(self.times, t_end, side="right"))
        if stop > self.next_sample:
            ts = self.times[self.next_sample : stop]
            self._store(stop, values(ts)[0] if callable(values) else values)

    def _store(self, stop: int, vals) -> None:
        """Write samples ``next_sample:stop``, clipped to the allowed side of the contact."""
        self.samples[self.next_sample : stop] = self._clip(vals)
        self.next_sample = stop

    def _clip(self, vals):
        """Positions moved onto the allowed side of the contact."""
        c = self.contact
        # The exact solution never crosses the contact; clip the interpolant's
        # ~1e-12 rad wobble right next to an impact.
        return np.maximum(vals, c.bound) if c.side > 0 else np.minimum(vals, c.bound)

    def _max_step(self, rhs: Rhs) -> float:
        """The expected flight time when leaving the contact, else unbounded.

        Bounds a step so one step never swallows a bounce and the next one; the
        probes in ``_find_impact`` then see every crossing.
        """
        c = self.contact
        if self.gap(self.y[0]) > 1e-9:
            return np.inf
        accel = -c.side * rhs(self.t, self.y)[1]
        speed = c.side * self.y[1]
        if accel <= 0 or speed <= 0:
            return np.inf
        return max(2.0 * speed / accel, 1e-6)

    def _fly(self, seg_end: float, stop_when: Condition | None = None) -> str | None:
        """Fly to ``seg_end``, the first impact ("impact") or ``stop_when`` ("condition")."""
        if seg_end - self.t <= 1e-13:
            self.t = seg_end
            return None
        if self._arriving():
            self._impact(self.t, self.y)
            return "impact"
        from scipy.integrate import DOP853  # here: a compile from the cache never needs scipy

        rhs = self.make_rhs(self.t, seg_end)
        solver = DOP853(
            rhs, self.t, self.y, seg_end, rtol=RTOL, atol=ATOL, max_step=self._max_step(rhs)
        )
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                raise ParameterError(
                    f"the stroke cannot be integrated at t = {solver.t:g} s: "
                    f"{message}; check the grip and gravity profiles"
                )
            dense = solver.dense_output()
            stop = int(np.searchsorted(self.times, solver.t, side="right"))
            probes = solver.t_old + (solver.t - solver.t_old) * _FRACTIONS
            points = np.concatenate([self.times[self.next_sample : stop], probes])
            values = dense(points)
            hit = self._find_impact(dense, solver.t_old, points, values[0])
            if stop_when is not None:
                t_c = _first_root(stop_when, dense, solver.t_old, points, values, hit)
                if t_c is not None:
                    self._fill(t_c, dense)
                    self.t, self.y = t_c, dense(t_c)
                    self.y[0] = self._clip(self.y[0])
                    return "condition"
            if hit is not None:
                self._fill(hit, dense)
                self._impact(hit, dense(hit))
                return "impact"
            self._store(stop, values[0][: len(points) - len(probes)])
        self.t, self.y = solver.t, solver.y.copy()
        return None

    def _arriving(self) -> bool:
        """On the contact and moving into it: the last segment ended at an impact.

        A flight that lands exactly on a profile breakpoint (a designed grip changes
        at its impacts) ends its segment on the head, not past it; the next segment's
        stepper would see the crossing only at its first probe point."""
        c = self.contact
        return self.gap(self.y[0]) <= ANGLE_ROUNDOFF and c.side * self.y[1] < 0

    def _find_impact(
        self, dense, t_old: float, points: np.ndarray, positions: np.ndarray
    ) -> float | None:
        """First crossing into the contact in this step, from positions at ``points``."""
        # A sample time that float round-off puts just before the step's start (a
        # segment skipped as shorter than 1e-13 s) is no crossing: the step starts there.
        gaps = np.where(points > t_old, self.gap(positions), np.abs(self.gap(positions)))
        if gaps.min() >= 0:
            return None
        order = np.argsort(points)
        points, gaps = points[order], gaps[order]
        j = int(np.flatnonzero(gaps < 0)[0])
        a = points[j - 1] if j > 0 else t_old
        b = points[j]
        position = _position_of(dense)
        # A step that starts just off the head (a flight ending right after a
        # breakpoint) crosses before its first probe: bracket from its start.
        if (gaps[j - 1] if j > 0 else self.gap(position(t_old))) <= 0:
            a = self._positive_point(dense, a, b)
            if a is None:
                # An excursion too small to resolve: a touch, recorded where the stick
                # is first seen on the head so that time always moves on.
                return b
        return _brentq(lambda s: self.gap(position(s)), a, b, xtol=ROOT_XTOL, rtol=1e-15)

    def _positive_point(self, dense, a: float, b: float) -> float | None:
        """A point strictly off the contact before the first crossing in (a, b)."""
        fine = np.linspace(a, b, 66)[1:-1]
        gaps = self.gap(dense(fine)[0])
        for k, g in enumerate(gaps):
            if g < 0:
                break
            if g > 0:
                return fine[k]
        return None

    def _impact(self, t_hit: float, y_hit: np.ndarray) -> None:
        c = self.contact
        if len(self.impact_times) >= MAX_IMPACTS:
            raise ParameterError(
                f"more than {MAX_IMPACTS} impacts: raise the rest threshold "
                f"(now {c.rest_threshold:g} rad/s) or lower the restitution"
            )
        speed = abs(float(y_hit[1]))
        rebound = c.restitution * speed
        self.impact_times.append(float(t_hit))
        self.impact_speeds.append(speed)
        self.t = float(t_hit)
        self.resting = rebound < c.rest_threshold
        self.rebound_speeds.append(0.0 if self.resting else rebound)
        self.y = np.array([c.bound, 0.0 if self.resting else c.side * rebound])

    def _contact_accel(self, lo: float, hi: float) -> Callable[[float], float]:
        """Outward acceleration at the contact with zero velocity, inside [lo, hi]."""
        rhs = self.make_rhs(lo, hi)
        at_rest = np.array([self.contact.bound, 0.0])
        return lambda t: self.contact.side * float(rhs(t, at_rest)[1])

    def _rest(self, t_stop: float) -> None:
        """Stay on the contact until lift-off or ``t_stop``."""
        t_lift = self._liftoff(t_stop)
        end = t_stop if t_lift is None else t_lift
        self._fill(end, self.contact.bound)
        self.t = end
        self.y = np.array([self.contact.bound, 0.0])
        if t_lift is not None:
            self.resting = False

    def _liftoff(self, t_stop: float) -> float | None:
        """First time in [t, t_stop) when the contact acceleration turns outward."""
        bounds = [self.t, *[e for e in self.edges if self.t < e < t_stop], t_stop]
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
            q = self._contact_accel(lo, hi)
            ts = np.linspace(lo, hi, LIFTOFF_PROBES)
            qs = np.array([q(s) for s in ts])
            up = np.flatnonzero(qs > 0)
            if not up.size:
                continue
            k = up[0]
            if k == 0:
                return lo
            return _brentq(q, ts[k - 1], ts[k], xtol=ROOT_XTOL)
        return None


def _first_root(
    condition: Condition,
    dense,
    t_old: float,
    points: np.ndarray,
    values: np.ndarray,
    before: float | None,
) -> float | None:
    """First time in this step (and not after ``before``) where ``condition`` turns >= 0.

    ``condition`` was < 0 at ``t_old``; ``values`` (2, m) is the state at ``points``.
    """
    order = np.argsort(points)
    ts, states = points[order], values[:, order]
    ok = np.flatnonzero(condition(ts, states[0], states[1]) >= 0)
    if not ok.size or (before is not None and ts[ok[0]] > before):
        return None
    j = int(ok[0])
    a = ts[j - 1] if j > 0 else t_old

    def f(s: float) -> float:
        y = dense(s)
        return float(condition(s, float(y[0]), float(y[1])))

    return _brentq(f, a, ts[j], xtol=ROOT_XTOL) if f(a) < 0 else a


def _brentq(f, a: float, b: float, **options) -> float:
    # Imported on first use: start-up of a command that simulates nothing stays
    # free of scipy (half a second of imports).
    from scipy.optimize import brentq

    return brentq(f, a, b, **options)


def _position_of(dense) -> Callable[[float], float]:
    """The dense output's position as a plain-float function, for fast root finding.

    Evaluates DOP853's interpolant (nested in x and 1 − x, as scipy's
    ``Dop853DenseOutput`` does, reading its ``F``, ``h``, ``t_old`` and
    ``y_old``) on Python floats; falls back to the dense output object for
    other steppers.  Why not call the dense output itself: brentq evaluates it
    a few thousand times per library build, and each call of scipy's object
    costs ~13 µs of array wrapping against ~1.5 µs here, about 10 % of a cold
    simulation of the 17-stroke library.  The results are the same to the
    bit; tests/test_hybrid.py pins them to scipy's, so a scipy that changes
    its interpolant fails there, not silently in the impact times.
    """
    try:
        coeffs = [float(f) for f in reversed(dense.F[:, 0])]
        t_old, h, y_old = float(dense.t_old), float(dense.h), float(dense.y_old[0])
    except AttributeError:
        return lambda s: float(dense(s)[0])

    def position(s: float) -> float:
        x = (s - t_old) / h
        y = 0.0
        for i, f in enumerate(coeffs):
            y = (y + f) * (x if i % 2 == 0 else 1.0 - x)
        return y + y_old

    return position
