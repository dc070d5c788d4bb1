"""Listening-test statistics against the thesis's figures, scipy and hand computation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from drumc.errors import ParameterError
from drumc.listen import stats as ls

# Thesis Ch. 6: 22 listeners, 10 pairs; incorrect counts mean 4.227 (= 93/22),
# SD 2.6535; 50000 simulated guessing experiments: mean 5.0005, SD 1.5643.
OBS_MEAN, OBS_SD, N = 4.227, 2.6535, 22
SIM_MEAN, SIM_SD = 5.0005, 1.5643
THESIS_T, THESIS_P = -1.1774, 0.2474


def test_thesis_t_with_the_unrounded_observed_mean():
    # 4.227 is 93/22 rounded; with the simulated group as one experiment of
    # n2 = 22 listeners, Eqs. 23-24 give the thesis's t to all printed digits.
    w = ls.welch_from_stats(93 / 22, OBS_SD, N, SIM_MEAN, SIM_SD, N)
    assert round(w.t, 4) == THESIS_T
    assert w.df == pytest.approx(34.02, abs=0.01)
    assert w.p == pytest.approx(THESIS_P, abs=3e-4)


def test_thesis_figures_lie_inside_the_rounding_of_the_printed_inputs():
    ts, ps = [], []
    for d in itertools.product((-5e-4, 5e-4), (-5e-5, 5e-5), (-5e-5, 5e-5), (-5e-5, 5e-5)):
        w = ls.welch_from_stats(
            OBS_MEAN + d[0], OBS_SD + d[1], N, SIM_MEAN + d[2], SIM_SD + d[3], N
        )
        ts.append(w.t)
        ps.append(w.p)
    # t is monotone in each input, so the corners bound it; p likewise.
    assert min(ts) <= THESIS_T <= max(ts)
    assert min(ps) <= THESIS_P + 5e-5 and THESIS_P - 5e-5 <= max(ps)


def test_other_simulated_group_sizes_miss_the_thesis_t():
    for n2 in (21, 23, 50, 50_000):
        w = ls.welch_from_stats(93 / 22, OBS_SD, N, SIM_MEAN, SIM_SD, n2)
        assert abs(w.t - THESIS_T) > 5e-3


def test_welch_df_by_hand():
    # s1²/n1 = 4/4 = 1, s2²/n2 = 9/9 = 1 -> df = 4 / (1/3 + 1/8) = 96/11
    w = ls.welch_from_stats(1.0, 2.0, 4, 0.0, 3.0, 9)
    assert w.t == pytest.approx(1 / math.sqrt(2))
    assert w.df == pytest.approx(96 / 11)
    assert w.p == pytest.approx(2 * stats.t.sf(1 / math.sqrt(2), 96 / 11))


@settings(max_examples=40, deadline=None)
@given(
    m1=st.floats(-10, 10),
    m2=st.floats(-10, 10),
    s1=st.floats(0.1, 5),
    s2=st.floats(0.1, 5),
    n1=st.integers(2, 200),
    n2=st.integers(2, 200),
)
def test_welch_matches_scipy(m1, m2, s1, s2, n1, n2):
    ours = ls.welch_from_stats(m1, s1, n1, m2, s2, n2)
    ref = stats.ttest_ind_from_stats(m1, s1, n1, m2, s2, n2, equal_var=False)
    assert ours.t == pytest.approx(ref.statistic, rel=1e-9, abs=1e-12)
    assert ours.p == pytest.approx(ref.pvalue, rel=1e-7, abs=1e-12)


def test_welch_rejects_degenerate_groups():
    with pytest.raises(ParameterError):
        ls.welch_from_stats(1, 1, 1, 0, 1, 5)
    with pytest.raises(ParameterError):
        ls.welch_from_stats(1, 0, 5, 0, 0, 5)


def test_guesser_simulation_reproduces_the_thesis_population():
    sim = ls.simulate_guessers(np.full(N, 10), runs=50_000, seed=1)
    # Each run's mean has SD sqrt(2.5/22); averaged over 50000 runs: SE ~0.0015.
    assert sim.mean == pytest.approx(5.0, abs=0.006)
    # E[s] < sigma = sqrt(2.5) (Jensen); the thesis's 1.5643 is within 3 SE (~0.001 each).
    assert sim.sd < math.sqrt(2.5)
    assert sim.sd == pytest.approx(SIM_SD, abs=0.004)
    again = ls.simulate_guessers(np.full(N, 10), runs=50_000, seed=1)
    assert (again.mean, again.sd) == (sim.mean, sim.sd)


def test_guesser_simulation_blocks_do_not_change_the_mean_of_uneven_trials(monkeypatch):
    trials = np.array([10, 4, 6, 10, 8])
    monkeypatch.setattr(ls, "_SIM_BLOCK", 50)
    sim = ls.simulate_guessers(trials, runs=20_000, seed=3)
    assert sim.mean == pytest.approx(trials.mean() / 2, abs=0.02)


def _binom_pmf(k, n, p):
    return math.comb(n, k) * p**k * (1 - p) ** (n - k)


def test_binomial_test_by_hand():
    # 127 correct of 220 (the thesis's 93 incorrect); symmetric null -> 2·P(X >= 127).
    b = ls.binomial_test(127, 220)
    hand = 2 * sum(_binom_pmf(k, 220, 0.5) for k in range(127, 221))
    assert b.p == pytest.approx(hand, rel=1e-9)
    assert b.ci95[0] < 127 / 220 < b.ci95[1]


def test_tost_by_hand():
    t = ls.tost_proportion(127, 220, 0.4, 0.6)
    p_low = sum(_binom_pmf(k, 220, 0.4) for k in range(127, 221))
    p_high = sum(_binom_pmf(k, 220, 0.6) for k in range(0, 128))
    assert t.p_low == pytest.approx(p_low, rel=1e-9)
    assert t.p_high == pytest.approx(p_high, rel=1e-9)
    assert t.p == max(t.p_low, t.p_high)
    assert not t.equivalent
    # Exactly at chance with many trials, equivalence is shown.
    assert ls.tost_proportion(500, 1000, 0.45, 0.55).equivalent


def _brute_power(n, low, high, alpha, true_p):
    region = [
        k
        for k in range(n + 1)
        if sum(_binom_pmf(i, n, low) for i in range(k, n + 1)) <= alpha
        and sum(_binom_pmf(i, n, high) for i in range(k + 1)) <= alpha
    ]
    return sum(_binom_pmf(k, n, true_p) for k in region)


@pytest.mark.parametrize("n", [5, 20, 37, 60, 91])
def test_tost_power_matches_brute_force(n):
    got = ls.tost_power(np.array([n]), 0.25, 0.75, 0.05, 0.5)[0]
    assert got == pytest.approx(_brute_power(n, 0.25, 0.75, 0.05, 0.5), abs=1e-12)


def test_trials_needed_is_the_first_n_reaching_the_power():
    need = ls.tost_trials_needed(0.25, 0.75)
    powers = [_brute_power(n, 0.25, 0.75, 0.05, 0.5) for n in range(1, need.exact + 1)]
    assert powers[-1] >= 0.8
    assert max(powers[:-1]) < 0.8


def test_trials_needed_agrees_with_the_normal_approximation():
    # n = (z_.95 + z_.9)^2 * 0.25 / 0.1^2 = 214.1 -> 215 for bounds 0.4..0.6.
    need = ls.tost_trials_needed(0.4, 0.6)
    assert need.normal_approx == 215
    assert abs(need.exact - need.normal_approx) / need.normal_approx < 0.03


def test_bad_bounds_are_parameter_errors():
    with pytest.raises(ParameterError, match="bounds"):
        ls.tost_proportion(5, 10, 0.6, 0.4)
    with pytest.raises(ParameterError, match="inside the bounds"):
        ls.tost_trials_needed(0.55, 0.7)
