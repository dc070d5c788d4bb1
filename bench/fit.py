"""Accuracy of ``drumc fit`` on recordings drumc did not synthesize.

Run as ``.venv/bin/python bench/fit.py`` (about 1-2 minutes on 2 cores).

Each case is a stroke whose impacts come from the closed-form bounce solution,
sounded by the independent synthesizer in ``bench/recordings.py`` (damped
sine pairs and noise clicks, not drumc's snare), with white noise at 30 dB
SNR, 0.2-0.8 s of noise before the stroke is triggered and a random latency
of 0-50 ms after the trigger.  The fit is told the trigger time (as a
recording rig knows when it sent the stroke) and nothing else.  Printed per
case: the detector's misses and extras against the true impacts, and the
errors of the fitted restitution, grip and latency against the targets
(±0.01, ±5 % — for a zero grip ±2.5 m/s², 5 % of the smallest non-zero grip
here —, ±1 ms), with theta0 fitted and with theta0 given (the arm's
commanded starting angle).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from recordings import RATE, recording  # noqa: E402

from drumc.errors import DrumcError  # noqa: E402
from drumc.fit.model import FitSetup  # noqa: E402
from drumc.fit.onsets import detect_onsets, one_stroke  # noqa: E402
from drumc.fit.recording import Recording  # noqa: E402
from drumc.fit.solve import fit_onsets  # noqa: E402

# (restitution, grip m/s², theta0 rad, extra knocks s after the first impact)
CASES = [
    (0.90, 0.0, 0.25, ()),
    (0.86, 0.0, 0.50, ()),
    (0.86, 50.0, 0.25, ()),
    (0.80, 100.0, 0.50, ()),
    (0.90, 150.0, 0.30, ()),
    (0.85, 150.0, 0.10, ()),
    (0.88, 100.0, 0.00, ()),
    (0.75, 50.0, 0.50, ()),
    (0.70, 100.0, 0.40, ()),
    (0.60, 50.0, 0.50, ()),
    (0.86, 100.0, 0.30, (0.09,)),  # a knock between the first two bounces
]
TOLERANCE = {"restitution": 0.01, "grip_share": 0.05, "grip_zero": 2.5, "latency": 1e-3}
MIN_BOUNCES = 15  # the targets are stated for strokes of 15-25 detected bounces
MATCH_S = 1e-3  # a detected onset within this of a true impact found it


def detector_report(times: np.ndarray, truth) -> tuple[list[int], list[float], np.ndarray]:
    """(indices of missed impacts, extra onset times, timing errors of the found ones)."""
    true = truth.impact_times
    missed = [k for k, t in enumerate(true) if np.min(np.abs(times - t), initial=1) > MATCH_S]
    extras = [float(t) for t in times if np.min(np.abs(true - t)) > MATCH_S]
    found = [t for t in times if np.min(np.abs(true - t)) <= MATCH_S]
    errors = np.array([t - true[np.argmin(np.abs(true - t))] for t in found])
    return missed, extras, errors


def grip_ok(error: float, grip: float) -> bool:
    if grip == 0:
        return abs(error) <= TOLERANCE["grip_zero"]
    return abs(error) <= TOLERANCE["grip_share"] * grip


def run_case(i: int, case) -> dict:
    c, grip, theta0, clicks = case
    samples, truth = recording(c, grip, theta0, seed=100 + i, clicks=clicks)
    onsets = one_stroke(detect_onsets(Recording(samples.astype(float), RATE, "case")), "case")
    missed, extras, timing = detector_report(onsets.times, truth)
    speeds = truth.impact_speeds
    quietest_found = min(
        (20 * np.log10(speeds[k] / speeds[0]) for k in range(len(speeds)) if k not in missed),
        default=np.nan,
    )
    out = {
        "case": case,
        "detected": len(onsets.times),
        "impacts": len(speeds),
        "missed": missed,
        "extras": extras,
        "timing": timing,
        "missed_db": [20 * np.log10(speeds[k] / speeds[0]) for k in missed],
        "quietest_found_db": quietest_found,
    }
    for mode, setup in (
        ("theta0 fitted", FitSetup(trigger=truth.silence)),
        ("theta0 given", FitSetup(trigger=truth.silence, theta0=theta0)),
    ):
        t0 = time.perf_counter()
        try:
            fit = fit_onsets(onsets.times, setup)
        except DrumcError as error:
            out[mode] = {"error": error.message}
            continue
        out[mode] = {
            "restitution": fit.restitution - c,
            "grip": fit.grip[0] - grip,
            "grip_sd": fit.uncertainties["grip"][0],
            "latency": fit.latency - truth.latency,
            "latency_sd": fit.uncertainties["latency_s"],
            "rms": fit.rms,
            "seconds": time.perf_counter() - t0,
        }
    return out


def print_case(i: int, r: dict) -> list[tuple[str, bool]]:
    c, grip, theta0, clicks = r["case"]
    premise = r["detected"] - len(r["extras"]) >= MIN_BOUNCES
    knock = f", {len(clicks)} extra knock" if clicks else ""
    print(
        f"case {i + 1}: c {c:.2f}, grip {grip:g} m/s², theta0 {theta0:.2f} rad{knock}"
        + ("" if premise else f"  [fewer than {MIN_BOUNCES} bounces: outside the premise]")
    )
    timing = r["timing"] * 1e3
    misses = (
        ", ".join(
            f"#{k + 1} ({db:.0f} dB)" for k, db in zip(r["missed"], r["missed_db"], strict=True)
        )
        or "none"
    )
    print(
        f"  detector: {r['detected']} onsets for {r['impacts']} impacts; timing "
        f"{timing.mean():+.3f} ± {timing.std():.3f} ms (max |{np.abs(timing).max():.3f}|); "
        f"missed {misses}; extras {len(r['extras'])}"
    )
    verdicts = []
    for mode in ("theta0 fitted", "theta0 given"):
        f = r[mode]
        if "error" in f:
            print(f"  {mode:13}: {f['error']}")
            verdicts.append((mode, False))
            continue
        ok_c = abs(f["restitution"]) <= TOLERANCE["restitution"]
        ok_g = grip_ok(f["grip"], grip)
        ok_l = abs(f["latency"]) <= TOLERANCE["latency"]
        share = f" ({100 * f['grip'] / grip:+.1f} %)" if grip else ""
        print(
            f"  {mode:13}: restitution {f['restitution']:+.5f} {_mark(ok_c)}  grip "
            f"{f['grip']:+.2f} m/s²{share} (sd {f['grip_sd']:.2f}) {_mark(ok_g)}  latency "
            f"{f['latency'] * 1e3:+.3f} ms (sd {f['latency_sd'] * 1e3:.3f}) {_mark(ok_l)}  "
            f"rms {f['rms'] * 1e3:.3f} ms, {f['seconds']:.1f} s"
        )
        if premise:
            verdicts.append((mode, ok_c and ok_g and ok_l))
    return verdicts


def _mark(ok: bool) -> str:
    return "ok" if ok else "MISS"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=len(CASES), help="run the first N cases")
    args = parser.parse_args()
    start = time.perf_counter()
    verdicts, results = [], []
    for i, case in enumerate(CASES[: args.cases]):
        results.append(run_case(i, case))
        verdicts += print_case(i, results[-1])
    for mode in ("theta0 fitted", "theta0 given"):
        mine = [ok for m, ok in verdicts if m == mode]
        print(
            f"{mode}: {sum(mine)} of {len(mine)} cases with >= {MIN_BOUNCES} bounces meet "
            "all three targets"
        )
    found = [r["quietest_found_db"] for r in results]
    missed = [db for r in results for db in r["missed_db"]]
    print(
        f"detector: quietest impact found {min(found):.1f} dB below the first; "
        f"{len(missed)} impacts missed, the loudest of them "
        f"{max(missed, default=float('nan')):.1f} dB below its first; "
        f"{sum(len(r['extras']) for r in results)} extra onsets"
    )
    print(f"total {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
