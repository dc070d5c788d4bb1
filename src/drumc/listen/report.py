"""Plain-text rendering of an analysis report (the dict from ``analyze``)."""

from __future__ import annotations

ALPHA = 0.05


def format_report(r: dict) -> str:
    """The report as lines of text for a terminal."""
    parts = [
        _descriptive(r),
        _by_type(r),
        _correlations(r),
        _thesis_test(r),
        _sound_tests(r),
        "Conclusion: " + conclusion(r),
    ]
    return "\n\n".join(parts) + "\n"


def _f(x, fmt=".4f") -> str:
    return "n/a" if x is None else format(x, fmt)


def _descriptive(r) -> str:
    inc, sim = r["incorrect"], r["similarity"]
    lines = [
        f"Listening test: {len(r['participants'])} participants, {r['trials']} trials",
        "",
        "participant  trials  incorrect  confidence  similarity",
    ]
    lines += [
        f"{p['id']:<12} {p['trials']:>6}  {p['incorrect']:>9}  "
        f"{p['mean_confidence']:>10.2f}  {p['mean_similarity']:>10.2f}"
        for p in r["participants"]
    ]
    lines += [
        "",
        f"incorrect per participant: mean {_f(inc['mean'])}, SD {_f(inc['sd'])} "
        f"(proportion incorrect {_f(inc['proportion'])})",
        f"similarity (1-5): mean {_f(sim['trials']['mean'])}, SD {_f(sim['trials']['sd'])}"
        f" over trials; per-participant means SD {_f(sim['per_participant']['sd'])}",
    ]
    return "\n".join(lines)


def _by_type(r) -> str:
    lines = ["by stroke type:       trials  incorrect  proportion  similarity  binomial p"]
    for kind, s in r["by_stroke_type"].items():
        lines.append(
            f"  {kind:<18} {s['trials']:>7}  {s['incorrect']:>9}  "
            f"{s['proportion_incorrect']:>10.4f}  {s['similarity']['mean']:>10.2f}  "
            f"{s['binomial_p']:>10.4f}"
        )
    return "\n".join(lines)


def _correlations(r) -> str:
    rows = [
        ("point-biserial r, confidence vs correct (trials)", r["confidence_vs_correct"]),
        ("point-biserial r, similarity vs correct (trials)", r["similarity_vs_correct"]),
        (
            "Pearson r, mean confidence vs incorrect (listeners)",
            r["listener_confidence_vs_incorrect"],
        ),
    ]
    return "\n".join(f"{label}: {_f(c['r'])} (p {_f(c['p'])}, n {c['n']})" for label, c in rows)


def _thesis_test(r) -> str:
    w = r["welch"]
    return (
        f"Thesis test (Welch, observed incorrect counts vs {w['runs']} simulated "
        f"guessing experiments, seed {w['seed']}):\n"
        f"  observed mean {_f(w['observed_mean'])} SD {_f(w['observed_sd'])} n {w['n1']}; "
        f"simulated mean {_f(w['simulated_mean'])} SD {_f(w['simulated_sd'])} n {w['n2']}\n"
        f"  t = {_f(w['t'])}, df = {_f(w['df'], '.2f')}, p = {_f(w['p'])}"
    )


def _sound_tests(r) -> str:
    b, lt, e, n = r["binomial"], r["listener_t_test"], r["equivalence"], r["trials_needed"]
    ci_key = next(k for k in e if k.startswith("ci"))
    needed = (
        "more than the search limit"
        if n["trials"] is None
        else f"{n['trials']} trials (about {n['listeners_at_current_trials_each']} "
        f"listeners at the current trials each; normal approximation "
        f"{n['normal_approx_trials']})"
    )
    return "\n".join(
        [
            "Sound tests:",
            f"  exact binomial test vs chance: {b['correct']}/{b['trials']} correct "
            f"({_f(b['proportion_correct'])}), p = {_f(b['p'])}, 95% CI "
            f"{_f(b['ci95'][0])}..{_f(b['ci95'][1])}",
            f"  listener-level t-test of proportion correct vs 0.5: t = {_f(lt['t'])}, "
            f"df = {lt['df']}, p = {_f(lt['p'])}",
            f"  equivalence (TOST, bounds {e['bounds'][0]}..{e['bounds'][1]}, alpha {e['alpha']}): "
            f"p = {_f(e['p'])}, {ci_key[2:]}% CI {_f(e[ci_key][0])}..{_f(e[ci_key][1])} -> "
            + ("equivalent within the bounds" if e["equivalent"] else "equivalence NOT shown"),
            f"  trials needed for TOST at alpha {n['alpha']}, power {n['power']} "
            f"(true proportion {n['assumed_true_proportion']}): {needed}",
        ]
    )


def conclusion(r: dict) -> str:
    """The plain-words reading of an analysis report."""
    parts = [
        _thesis_verdict(r["welch"]),
        _binomial_verdict(r["binomial"]),
        _clustering(r),
        _equivalence_verdict(r["equivalence"]),
    ]
    return " ".join(p for p in parts if p)


def _thesis_verdict(w) -> str:
    if w["p"] < ALPHA:
        return f"The thesis's test finds a significant difference from guessing (p = {w['p']:.4f})."
    return (
        f"The thesis's test finds no significant difference from guessing (p = {w['p']:.4f}). "
        "That is not evidence that listeners cannot tell the two apart: a small test misses "
        "real differences, and only an equivalence test can support such a claim."
    )


def _binomial_verdict(b) -> str:
    if b["p"] < ALPHA:
        side = "better" if b["proportion_correct"] > 0.5 else "worse"
        return (
            f"Pooled over all trials, listeners told the human from drumc {side} than "
            f"chance (exact binomial p = {b['p']:.4f})."
        )
    return (
        f"Pooled over all trials, accuracy did not differ significantly from chance "
        f"(exact binomial p = {b['p']:.4f})."
    )


def _equivalence_verdict(e) -> str:
    lo, hi = e["bounds"]
    if e["equivalent"]:
        return (
            f"The equivalence test shows accuracy between {lo} and {hi} (p = {e['p']:.4f}): "
            "within those bounds, listeners were at chance."
        )
    return (
        f"The equivalence test does not show accuracy within {lo}..{hi} (p = {e['p']:.4f}), "
        "so indistinguishability is not established."
    )


def _clustering(r) -> str:
    b, lt, w = r["binomial"], r["listener_t_test"], r["welch"]
    if lt["p"] is None or (b["p"] < ALPHA) == (lt["p"] < ALPHA):
        return ""
    return (
        f"The two chance tests disagree: listeners differ (SD of incorrect counts "
        f"{w['observed_sd']:.2f}, against {w['simulated_sd']:.2f} for guessers), so trials "
        f"of one listener are not independent, and the listener-level t-test "
        f"(p = {lt['p']:.4f}) is the safer reading."
    )
