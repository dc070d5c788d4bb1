"""The analysis of a listening test: descriptive figures and both families of tests.

``analyze(trials, ...)`` returns a plain dict (what ``--json`` prints);
``format_report(report)`` renders it for people.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import stats

from ..errors import ParameterError
from . import stats as lstats
from .report import conclusion
from .responses import Trials


def analyze(
    trials: Trials, *, runs: int = 50_000, seed: int = 0, bounds: tuple[float, float] = (0.4, 0.6)
) -> dict:
    """Every figure of the report, as JSON-ready values (None where undefined)."""
    ids, index = np.unique(trials.participant, return_inverse=True)
    if len(ids) < 2:
        raise ParameterError(f"the analysis needs at least 2 participants (got {len(ids)})")
    heard = np.bincount(index)
    incorrect = np.bincount(index, weights=~trials.correct).astype(int)
    correct_total = int(trials.correct.sum())
    welch, sim = lstats.thesis_welch(incorrect, heard, runs=runs, seed=seed)
    report = {
        "participants": _per_participant(trials, ids, index, heard, incorrect),
        "trials": len(trials),
        "incorrect": _summary(incorrect) | {"proportion": float(incorrect.sum() / len(trials))},
        "similarity": _similarity(trials, index),
        "by_stroke_type": _by_stroke_type(trials),
        "confidence_vs_correct": _point_biserial(trials.correct, trials.confidence),
        "similarity_vs_correct": _point_biserial(trials.correct, trials.similarity),
        "listener_confidence_vs_incorrect": _pearson(incorrect, trials.confidence, index),
        "welch": _welch_dict(welch, sim),
        "listener_t_test": _listener_t(incorrect, heard),
        "binomial": _binomial_dict(lstats.binomial_test(correct_total, len(trials))),
        "equivalence": _tost_dict(lstats.tost_proportion(correct_total, len(trials), *bounds)),
        "trials_needed": _needed_dict(lstats.tost_trials_needed(*bounds), heard),
    }
    return report | {"conclusion": conclusion(report)}


def _summary(values) -> dict:
    values = np.asarray(values, dtype=float)
    sd = float(values.std(ddof=1)) if len(values) > 1 else None
    return {
        "n": len(values),
        "mean": float(values.mean()),
        "sd": sd,
        "median": float(np.median(values)),
        "min": float(values.min()),
        "max": float(values.max()),
    }


def _per_participant(trials, ids, index, heard, incorrect) -> list[dict]:
    conf = np.bincount(index, weights=trials.confidence) / heard
    sim = np.bincount(index, weights=trials.similarity) / heard
    return [
        {
            "id": str(p),
            "trials": int(h),
            "incorrect": int(i),
            "mean_confidence": float(c),
            "mean_similarity": float(s),
        }
        for p, h, i, c, s in zip(ids, heard, incorrect, conf, sim, strict=True)
    ]


def _similarity(trials, index) -> dict:
    per_listener = np.bincount(index, weights=trials.similarity) / np.bincount(index)
    return {"trials": _summary(trials.similarity), "per_participant": _summary(per_listener)}


def _by_stroke_type(trials) -> dict:
    out = {}
    for kind in np.unique(trials.stroke_type):
        mask = trials.stroke_type == kind
        ids, index = np.unique(trials.participant[mask], return_inverse=True)
        wrong = np.bincount(index, weights=~trials.correct[mask])
        n, k = int(mask.sum()), int(trials.correct[mask].sum())
        out[str(kind)] = {
            "trials": n,
            "incorrect": n - k,
            "proportion_incorrect": (n - k) / n,
            "incorrect_per_participant": _summary(wrong),
            "similarity": _summary(trials.similarity[mask]),
            "binomial_p": lstats.binomial_test(k, n).p,
        }
    return out


def _point_biserial(correct, ratings) -> dict:
    if np.ptp(correct.astype(int)) == 0 or np.ptp(ratings) == 0:
        return {
            "r": None,
            "p": None,
            "n": len(correct),
            "note": "undefined: correctness or the rating does not vary",
        }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = stats.pointbiserialr(correct, ratings)
    return {"r": float(result.statistic), "p": float(result.pvalue), "n": len(correct)}


def _pearson(incorrect, ratings, index) -> dict:
    """Across listeners: incorrect count vs mean rating (the thesis's scatter plot)."""
    mean_rating = np.bincount(index, weights=ratings) / np.bincount(index)
    if np.ptp(incorrect) == 0 or np.ptp(mean_rating) == 0:
        return {"r": None, "p": None, "n": len(incorrect), "note": "undefined: no variation"}
    result = stats.pearsonr(incorrect, mean_rating)
    return {"r": float(result.statistic), "p": float(result.pvalue), "n": len(incorrect)}


def _welch_dict(welch, sim) -> dict:
    return {
        "t": welch.t,
        "df": welch.df,
        "p": welch.p,
        "observed_mean": welch.mean1,
        "observed_sd": welch.sd1,
        "n1": welch.n1,
        "simulated_mean": welch.mean2,
        "simulated_sd": welch.sd2,
        "n2": welch.n2,
        "runs": sim.runs,
        "seed": sim.seed,
        "convention": "simulated group = one experiment with n2 = n1 guessing listeners; "
        "its mean and sample SD averaged over the runs (thesis Ch. 6)",
    }


def _listener_t(incorrect, heard) -> dict:
    share = 1 - incorrect / heard
    if np.ptp(share) == 0:
        return {
            "t": None,
            "df": len(share) - 1,
            "p": None,
            "mean_proportion_correct": float(share.mean()),
            "note": "undefined: every listener scored the same",
        }
    result = stats.ttest_1samp(share, 0.5)
    return {
        "t": float(result.statistic),
        "df": len(share) - 1,
        "p": float(result.pvalue),
        "mean_proportion_correct": float(share.mean()),
    }


def _binomial_dict(b) -> dict:
    return {
        "correct": b.correct,
        "trials": b.trials,
        "proportion_correct": b.proportion,
        "p": b.p,
        "ci95": list(b.ci95),
    }


def _tost_dict(t) -> dict:
    return {
        "bounds": [t.low, t.high],
        "alpha": t.alpha,
        "p_low": t.p_low,
        "p_high": t.p_high,
        "p": t.p,
        "equivalent": t.equivalent,
        f"ci{round(100 * (1 - 2 * t.alpha))}": list(t.ci),
    }


def _needed_dict(n, heard) -> dict:
    per = float(np.mean(heard))
    listeners = None if n.exact is None else int(np.ceil(n.exact / per))
    return {
        "trials": n.exact,
        "normal_approx_trials": n.normal_approx,
        "listeners_at_current_trials_each": listeners,
        "alpha": n.alpha,
        "power": n.power,
        "assumed_true_proportion": n.true_p,
        "method": "exact binomial TOST power, smallest total n reaching the power; "
        "assumes independent trials",
    }
