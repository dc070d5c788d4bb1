"""The fast version of bench/fit.py: recordings drumc did not synthesize (closed-form
impacts, an independent synthesizer, 30 dB SNR, silence before the stroke, an unknown
latency) fitted to the issue's targets: restitution ±0.01, grip ±5 % (±2.5 m/s² for
no grip), latency ±1 ms."""

import sys
from pathlib import Path

import pytest

from drumc.fit.model import FitSetup
from drumc.fit.onsets import detect_onsets, one_stroke
from drumc.fit.recording import Recording
from drumc.fit.solve import fit_onsets

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from recordings import RATE, recording  # noqa: E402

CASES = [  # restitution, grip, theta0, extra knocks, seed (as in bench/fit.py)
    (0.90, 0.0, 0.25, (), 100),
    (0.90, 150.0, 0.30, (), 104),
    (0.86, 100.0, 0.30, (0.09,), 110),
]


@pytest.mark.parametrize("c, grip, theta0, clicks, seed", CASES)
def test_a_fit_of_an_independent_recording_meets_the_targets(c, grip, theta0, clicks, seed):
    samples, truth = recording(c, grip, theta0, seed=seed, clicks=clicks)
    onsets = one_stroke(detect_onsets(Recording(samples.astype(float), RATE, "t")), "t")
    assert len(onsets.times) >= 15 + len(clicks)
    fit = fit_onsets(onsets.times, FitSetup(trigger=truth.silence))
    assert fit.restitution == pytest.approx(c, abs=0.01)
    assert fit.grip[0] == pytest.approx(grip, abs=max(0.05 * grip, 2.5))
    assert fit.latency == pytest.approx(truth.latency, abs=1e-3)
    assert (~fit.matched).sum() == len(clicks)  # a knock stays unpaired
