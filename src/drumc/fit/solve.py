"""Least-squares fit of the bounce model to the onset times of one stroke.

The residual of an onset is the model time of the impact it is paired with
minus its measured time.  The solver (``scipy.optimize.least_squares``,
soft-L1 loss, so a stray residual costs linearly rather than quadratically)
runs with the pairing held fixed, in two stages:

1. the first EARLY onsets paired with the bounces a linearised, geometric
   bounce assigns them (``start.geometric_start``: it tries every choice of
   the first two impacts, so an early extra knock or a missed early bounce
   does not shift the count), which places the stroke;
2. every onset paired to its nearest model impact, one to one
   (``model.pair``), redone after each solve until it no longer changes, so
   an extra onset stays unpaired and a missed one leaves its impact unpaired.

A fit whose paired onsets scatter by more than CONVERGED_RMS, or that pairs
too few of them, is refused with its best residual (FitError).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError
from ..physics.spec import BounceStroke
from . import FitError
from .model import MAX_THETA0, FitSetup, Layout, Model, initial_values, pair, stroke_spec
from .onsets import MIN_ONSETS
from .start import geometric_start

F_SCALE = 2.5e-4  # s: the soft-L1 loss turns linear beyond about this residual
EARLY = 8  # onsets paired in order in stage 1
MAX_ROUNDS = 5  # pairing rounds of stage 2
MAX_EVALUATIONS = 200  # engine calls per solve
CONVERGED_RMS = 1e-3  # s: paired onsets scattering more than this: not converged
MATCHED_SHARE = 0.6  # ... nor a fit pairing fewer than this share of the onsets
START_SHARE = 0.5  # the bounce series of the start must pair at least this share
INLIER = 4 * F_SCALE  # s: residuals counted in the uncertainty estimate
MISSING = 0.05  # s: the residual of an onset paired to an impact the model no longer makes
TAIL_S = 1.0  # s simulated past the last onset
START_GRIP = 50.0  # m/s²: the grip the solver starts from when θ0 is free


@dataclass(frozen=True)
class Fit:
    """A converged fit.  Per-onset arrays have the shape (N,) of ``onset_times``.

    uncertainties: one standard deviation per fitted value (Gauss-Newton, from
    the Jacobian at the solution, scaled by the spread of the inlier
    residuals); None for a fixed value.
    """

    restitution: float
    grip: tuple[float, ...]  # m/s², one value per knot
    grip_times: tuple[float, ...]  # s of the stroke's clock, one per knot
    theta0: float
    omega0: float
    latency: float
    uncertainties: dict
    onset_times: np.ndarray
    model_times: np.ndarray  # the paired impact's time (the nearest one's, if unpaired)
    residuals: np.ndarray  # model − measured, s
    matched: np.ndarray  # bool
    missed: tuple[float, ...]  # model impacts inside the onsets' span no onset matched
    evaluations: int
    setup: FitSetup = field(repr=False)

    @property
    def rms(self) -> float:
        """Root mean square of the paired residuals, s."""
        r = self.residuals[self.matched]
        return float(np.sqrt(np.mean(r * r))) if r.size else math.nan

    def values(self) -> dict:
        return {
            "restitution": self.restitution,
            "grip": self.grip,
            "theta0": self.theta0,
            "omega0": self.omega0,
            "latency_s": self.latency,
        }

    def stroke(self, length_samples: int, **changes) -> BounceStroke:
        """The fitted stroke as a spec; ``changes`` (restore, rest_threshold …) replace fields."""
        spec = stroke_spec(self.setup, self.values(), self.grip_times, length_samples)
        return replace(spec, **changes)


def fit_onsets(times, setup: FitSetup | None = None) -> Fit:
    """Fit the bounce model to onset ``times`` (s, increasing) of one stroke
    (``setup``: what is known; the Mini-ball on a snare, ω0 = 0 by default).

    Raises FitError, naming the best residual reached, if the fit does not converge.
    """
    times = np.asarray(times, dtype=float)
    setup = FitSetup() if setup is None else setup
    _check(times, setup)
    layout = Layout(setup)
    span = times[-1] - min(times[0], setup.trigger)
    grip_times = tuple(float(t) for t in np.linspace(0.0, span, setup.grip_knots))
    model = Model(layout, grip_times, int(math.ceil((span + TAIL_S) * 1000)))
    bounds = layout.bounds(times)
    start = geometric_start(times)
    _refuse_shapeless(start, times)
    values = initial_values(start.restitution, start.interval, setup, START_GRIP)
    x = np.clip(layout.vector(values, start.first), *bounds)
    x = _solve(model, times, x, bounds, (start.rows[:EARLY], start.cols[:EARLY]))
    for _ in range(MAX_ROUNDS):
        rows, cols = pair(times, model.times(x))
        if len(rows) <= len(x):
            break
        x = _solve(model, times, x, bounds, (rows, cols))
        again = pair(times, model.times(x))
        if np.array_equal(again[0], rows) and np.array_equal(again[1], cols):
            break
    return _result(model, times, x, layout, grip_times)


def _check(times: np.ndarray, setup: FitSetup) -> None:
    if times.ndim != 1 or len(times) < MIN_ONSETS:
        raise FitError(f"a fit needs at least {MIN_ONSETS} onsets, got {len(times)}")
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise FitError("onset times must be finite and strictly increasing")
    knots = setup.grip_knots
    if isinstance(knots, bool) or not isinstance(knots, int) or not 1 <= knots <= len(times) - 3:
        raise ParameterError(
            f"grip knots must be an integer in [1, {len(times) - 3}] for {len(times)} onsets "
            f"(each knot is one more unknown), got {knots!r}"
        )
    if setup.theta0 is not None and not setup.floor < setup.theta0 <= MAX_THETA0:
        raise ParameterError(
            f"theta0 must be above the drumhead ({setup.floor:.4f} rad) and at most "
            f"{MAX_THETA0} rad, got {setup.theta0:g}"
        )


def _refuse_shapeless(start, times: np.ndarray) -> None:
    """Onsets that not even a nearly geometric series follows are no bounce stroke:
    say so at once rather than after hundreds of simulations."""
    k, n = len(start.rows), len(times)
    if k >= max(MIN_ONSETS, math.ceil(START_SHARE * n)):
        return
    raise FitError(
        f"the fit did not converge: the onsets do not shrink like the bounces of one "
        f"stroke (the best bounce series pairs only {k} of {n} onsets)",
        hint="look at the onsets with --json; a recording of several strokes, or of "
        "something else, cannot be fitted",
    )


def _residuals(model: Model, times: np.ndarray, rows: np.ndarray, cols: np.ndarray):
    def fun(x):
        m = model.times(x)
        out = np.full(len(rows), MISSING)
        ok = cols < len(m)
        out[ok] = m[cols[ok]] - times[rows[ok]]
        return out

    return fun


def _solve(model: Model, times, x, bounds, pairs) -> np.ndarray:
    rows, cols = pairs
    sol = least_squares(
        _residuals(model, times, rows, cols),
        x,
        bounds=bounds,
        loss="soft_l1",
        f_scale=F_SCALE,
        x_scale=model.layout.scales(),
        diff_step=model.layout.steps(),
        max_nfev=MAX_EVALUATIONS,
    )
    return sol.x


def _result(model: Model, times, x, layout: Layout, grip_times) -> Fit:
    m = model.times(x)
    rows, cols = pair(times, m)
    matched = np.zeros(len(times), dtype=bool)
    matched[rows] = True
    model_times = np.full(len(times), np.nan)
    model_times[rows] = m[cols]
    for i in np.flatnonzero(~matched):
        if m.size:
            model_times[i] = m[np.argmin(np.abs(m - times[i]))]
    unpaired = np.delete(m, cols)
    missed = unpaired[(unpaired >= times[0]) & (unpaired <= times[-1])]
    values = layout.values(x)
    fit = Fit(
        restitution=values["restitution"],
        grip=values["grip"],
        grip_times=grip_times,
        theta0=values["theta0"],
        omega0=values["omega0"],
        latency=values["latency_s"],
        uncertainties={},
        onset_times=times,
        model_times=model_times,
        residuals=model_times - times,
        matched=matched,
        missed=tuple(float(t) for t in missed),
        evaluations=model.evaluations,
        setup=layout.setup,
    )
    _refuse_unconverged(fit)
    spread = uncertainties(model, times, x, rows, cols)
    return replace(fit, uncertainties=spread, evaluations=model.evaluations)


def _refuse_unconverged(fit: Fit) -> None:
    n, k = len(fit.onset_times), int(fit.matched.sum())
    close = int(np.sum(np.abs(fit.residuals[fit.matched]) <= INLIER))
    if k < max(MIN_ONSETS, math.ceil(MATCHED_SHARE * n)) or not fit.rms <= CONVERGED_RMS:
        raise FitError(
            f"the fit did not converge: its best model pairs {k} of {n} onsets with an rms "
            f"residual of {fit.rms * 1e3:.3g} ms ({close} within {INLIER * 1e3:g} ms) after "
            f"{fit.evaluations} simulations",
            hint="the onsets may not be one bounce stroke of this stick and drum; try "
            "--grip-knots or --omega0 free, and look at the onsets with --json",
        )


def uncertainties(model: Model, times, x, rows, cols) -> dict:
    """One standard deviation per physical value: G·s²(JᵀJ)⁻¹·Gᵀ over the inlier pairs.

    J is the residuals' Jacobian in solver coordinates, G the Jacobian of the
    physical values in them, s² the inliers' residual variance.
    """
    layout = model.layout
    fun = _residuals(model, times, rows, cols)
    base = fun(x)
    inlier = np.abs(base) <= INLIER
    out: dict[str, float | tuple[float | None, ...] | None] = dict.fromkeys(
        ("restitution", "grip", "theta0", "omega0", "latency_s")
    )
    n = len(x)
    if inlier.sum() <= n:
        return out
    jac, phys = np.empty((len(base), n)), np.empty((n, n))
    steps = layout.steps()
    for j in range(n):
        step = steps[j] * max(1.0, abs(x[j]))
        shifted = x.copy()
        shifted[j] += step
        jac[:, j] = (fun(shifted) - base) / step
        phys[:, j] = (layout.physical(shifted) - layout.physical(x)) / step
    jac, r = jac[inlier], base[inlier]
    s2 = float(r @ r) / (len(r) - n)
    # (JᵀJ)⁻¹ from the SVD of J with columns scaled to their typical size: positive by
    # construction, and a direction the data cannot determine gets a huge variance (a
    # pseudo-inverse would report it as known exactly).
    scale = layout.scales()
    _, sv, vt = np.linalg.svd(jac * scale, full_matrices=False)
    with np.errstate(divide="ignore"):
        inverse = (vt.T / sv**2) @ vt
    cov = phys @ (inverse * np.outer(scale, scale)) @ phys.T * s2
    sd = dict(zip(layout.physical_names, np.sqrt(np.clip(np.diag(cov), 0, None)), strict=True))
    out["restitution"] = _maybe(sd["restitution"])
    out["grip"] = tuple(_maybe(sd[f"grip{i}"]) for i in range(layout.setup.grip_knots))
    out["theta0"] = _maybe(sd.get("theta0"))
    out["omega0"] = _maybe(sd.get("omega0"))
    out["latency_s"] = _maybe(sd["latency_s"])
    return out


def _maybe(value) -> float | None:
    """A standard deviation; None for a fixed value, inf for one the data cannot fix."""
    if value is None:
        return None
    return float(value) if np.isfinite(value) else math.inf
