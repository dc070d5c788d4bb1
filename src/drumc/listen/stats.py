"""Statistics of a two-alternative listening test.

Two families live side by side:

* the thesis's test (Chapter 6): Welch's t-test of the listeners' incorrect
  counts against a simulated population of 50/50 guessers, with the
  Welch–Satterthwaite degrees of freedom (Eqs. 23–25);
* the sound version: an exact binomial test against chance, a listener-level
  t-test that respects the clustering of trials within listeners, and an
  equivalence test (TOST) on the proportion correct, with the number of trials
  an equivalence claim would need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..errors import ParameterError

# Simulated guesser counts are drawn in blocks of about this many values so
# memory stays bounded for any number of runs and listeners.
_SIM_BLOCK = 2_000_000


@dataclass(frozen=True, slots=True)
class WelchResult:
    """Welch's unequal-variance t-test of two groups given their summaries."""

    t: float
    df: float
    p: float
    mean1: float
    sd1: float
    n1: int
    mean2: float
    sd2: float
    n2: int


def welch_from_stats(
    mean1: float, sd1: float, n1: int, mean2: float, sd2: float, n2: int
) -> WelchResult:
    """Two-sided Welch t-test from group means, sample SDs and sizes.

    t = (m1 − m2) / sqrt(s1²/n1 + s2²/n2)                      (Eqs. 23–24)
    df = (s1²/n1 + s2²/n2)² / ((s1²/n1)²/(n1−1) + (s2²/n2)²/(n2−1))   (Eq. 25)
    p = 2 · P(T_df > |t|).
    """
    if n1 < 2 or n2 < 2:
        raise ParameterError(f"Welch's test needs at least 2 values per group (got {n1}, {n2})")
    if sd1 < 0 or sd2 < 0:
        raise ParameterError("standard deviations must be >= 0")
    v1, v2 = sd1**2 / n1, sd2**2 / n2
    if v1 + v2 == 0:
        raise ParameterError("Welch's test is undefined when both groups have zero variance")
    t = (mean1 - mean2) / math.sqrt(v1 + v2)
    df = (v1 + v2) ** 2 / (v1**2 / (n1 - 1) + v2**2 / (n2 - 1))
    p = float(2 * stats.t.sf(abs(t), df))
    return WelchResult(t, df, p, mean1, sd1, n1, mean2, sd2, n2)


@dataclass(frozen=True, slots=True)
class GuesserSimulation:
    """Mean over ``runs`` simulated experiments of the group mean and sample SD."""

    mean: float
    sd: float
    runs: int
    seed: int
    listeners: int


def simulate_guessers(trials: np.ndarray, runs: int, seed: int, chance: float = 0.5):
    """Simulate ``runs`` experiments in which every listener guesses.

    Parameters
    ----------
    trials : (n,) int
        Trials heard by each listener; simulated listener i hears as many.
    runs, seed : int
        Number of simulated experiments and the seed of the numpy Generator.
    chance : float
        Probability of an incorrect answer for a guesser.

    Returns
    -------
    GuesserSimulation
        The mean (over runs) of each run's mean incorrect count and of each
        run's sample SD (ddof=1) — the two figures the thesis reports.
    """
    trials = np.asarray(trials, dtype=np.int64)
    if runs < 1:
        raise ParameterError(f"--runs must be >= 1 (got {runs})")
    if trials.ndim != 1 or len(trials) < 2:
        raise ParameterError("the guesser simulation needs at least 2 listeners")
    rng = np.random.default_rng(seed)
    block = max(1, _SIM_BLOCK // len(trials))
    mean_sum = sd_sum = 0.0
    for start in range(0, runs, block):
        size = min(block, runs - start)
        counts = rng.binomial(trials[None, :], chance, size=(size, len(trials)))
        mean_sum += counts.mean(axis=1).sum()
        sd_sum += counts.std(axis=1, ddof=1).sum()
    return GuesserSimulation(mean_sum / runs, sd_sum / runs, runs, seed, len(trials))


def thesis_welch(incorrect: np.ndarray, trials: np.ndarray, runs: int = 50_000, seed: int = 0):
    """The thesis's test: observed incorrect counts vs simulated guessers.

    The simulated group is one simulated experiment with as many listeners as
    the real one (n2 = n1), its mean and SD averaged over ``runs`` runs; this
    is the convention that reproduces the thesis's t = −1.1774.

    Parameters
    ----------
    incorrect, trials : (n,) int
        Each listener's incorrect answers and trials heard.
    """
    incorrect = np.asarray(incorrect, dtype=float)
    sim = simulate_guessers(trials, runs, seed)
    welch = welch_from_stats(
        float(incorrect.mean()),
        float(incorrect.std(ddof=1)),
        len(incorrect),
        sim.mean,
        sim.sd,
        sim.listeners,
    )
    return welch, sim


@dataclass(frozen=True, slots=True)
class BinomialResult:
    correct: int
    trials: int
    proportion: float
    p: float
    ci95: tuple[float, float]


def binomial_test(correct: int, trials: int, chance: float = 0.5) -> BinomialResult:
    """Exact two-sided binomial test of ``correct`` of ``trials`` against chance."""
    _check_counts(correct, trials)
    result = stats.binomtest(correct, trials, chance, alternative="two-sided")
    ci = result.proportion_ci(confidence_level=0.95, method="exact")
    return BinomialResult(
        correct, trials, correct / trials, float(result.pvalue), (float(ci.low), float(ci.high))
    )


@dataclass(frozen=True, slots=True)
class ToSTResult:
    """Two one-sided exact binomial tests of lo < p < hi."""

    low: float
    high: float
    alpha: float
    p_low: float
    p_high: float
    p: float
    equivalent: bool
    ci: tuple[float, float]  # exact (1 − 2α) interval, the one TOST corresponds to


def tost_proportion(correct: int, trials: int, low: float, high: float, alpha: float = 0.05):
    """Equivalence test: is the proportion correct inside (low, high)?

    H0: p <= low or p >= high.  The two exact one-sided tests are
    P(X >= k | low) and P(X <= k | high); TOST's p is the larger one.
    """
    _check_counts(correct, trials)
    _check_bounds(low, high, alpha)
    p_low = float(stats.binomtest(correct, trials, low, alternative="greater").pvalue)
    p_high = float(stats.binomtest(correct, trials, high, alternative="less").pvalue)
    ci = stats.binomtest(correct, trials).proportion_ci(1 - 2 * alpha, method="exact")
    p = max(p_low, p_high)
    return ToSTResult(
        low, high, alpha, p_low, p_high, p, p < alpha, (float(ci.low), float(ci.high))
    )


def tost_power(n: np.ndarray, low: float, high: float, alpha: float = 0.05, true_p: float = 0.5):
    """Exact power of the binomial TOST for each trial count in ``n``.

    Parameters
    ----------
    n : (m,) int
        Total trial counts.

    Returns
    -------
    (m,) float
        P(both one-sided tests reject | true proportion ``true_p``).
    """
    n = np.asarray(n, dtype=np.int64)
    # Smallest k with P(X >= k | low) <= alpha; largest k with P(X <= k | high) <= alpha.
    k_low = stats.binom.isf(alpha, n, low) + 1
    k_high = stats.binom.ppf(alpha, n, high)
    k_high = np.where(stats.binom.cdf(k_high, n, high) > alpha, k_high - 1, k_high)
    power = stats.binom.cdf(k_high, n, true_p) - stats.binom.cdf(k_low - 1, n, true_p)
    return np.where(k_high >= k_low, power, 0.0)


@dataclass(frozen=True, slots=True)
class TrialsNeeded:
    exact: int | None  # smallest total trial count reaching the power (None: beyond search)
    normal_approx: int
    power: float
    alpha: float
    true_p: float


def tost_trials_needed(
    low: float,
    high: float,
    alpha: float = 0.05,
    power: float = 0.8,
    true_p: float = 0.5,
    max_trials: int = 200_000,
) -> TrialsNeeded:
    """Trials a binomial TOST needs to show equivalence with the given power.

    The exact figure scans n = 1, 2, … for the first n whose exact power (see
    :func:`tost_power`) reaches ``power``.  Exact binomial power saw-tooths in
    n, so a slightly larger n can dip below again; the normal approximation
    is the smooth reference.
    """
    _check_bounds(low, high, alpha)
    if not low < true_p < high:
        raise ParameterError(f"the assumed true proportion {true_p} must lie inside the bounds")
    approx = _normal_trials(low, high, alpha, power, true_p)
    step = 4096
    for start in range(1, max_trials + 1, step):
        n = np.arange(start, min(start + step, max_trials + 1))
        hits = np.nonzero(tost_power(n, low, high, alpha, true_p) >= power)[0]
        if len(hits):
            return TrialsNeeded(int(n[hits[0]]), approx, power, alpha, true_p)
    return TrialsNeeded(None, approx, power, alpha, true_p)


def _normal_trials(low, high, alpha, power, true_p) -> int:
    """Normal approximation; with the true value at the centre of symmetric bounds
    both one-sided tests share the type-II error: n = (z₁₋α + z₁₋β/2)² p(1−p)/δ²."""
    za = stats.norm.ppf(1 - alpha)
    if math.isclose(true_p - low, high - true_p):
        zb = stats.norm.ppf(1 - (1 - power) / 2)
    else:
        zb = stats.norm.ppf(power)
    delta = min(true_p - low, high - true_p)
    return math.ceil((za + zb) ** 2 * true_p * (1 - true_p) / delta**2)


def _check_counts(correct: int, trials: int) -> None:
    if trials < 1 or not 0 <= correct <= trials:
        raise ParameterError(f"need 0 <= correct <= trials >= 1 (got {correct}/{trials})")


def _check_bounds(low: float, high: float, alpha: float) -> None:
    if not 0 < low < high < 1:
        raise ParameterError(f"--bounds must satisfy 0 < LO < HI < 1 (got {low}, {high})")
    if not 0 < alpha < 0.5:
        raise ParameterError(f"alpha must be in (0, 0.5) (got {alpha})")
