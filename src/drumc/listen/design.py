"""The trial design: who hears which pair when, and on which side the human is.

Counterbalancing: with random permutations π of the participants and σ of
the pairs, participant p hears pair j with the human at B when
(π(p) + σ(j)) is odd.  For a fixed pair, π(p) runs through 0 … P−1, so the
human is at A for ⌈P/2⌉ or ⌊P/2⌋ participants — exactly half when P is even;
for a fixed participant the same holds over the pairs.  Trial order is an
independent random permutation per participant.  Both come from one logged
seed through numpy's SeedSequence.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Design:
    """participants: (P,) ids; order: (P, M) pair index per trial;
    human_b: (P, M) bool, indexed by pair: the human's file is B."""

    participants: tuple[str, ...]
    seed: int
    order: np.ndarray
    human_b: np.ndarray

    def trials(self, p: int) -> list[tuple[int, str]]:
        """(pair index, human position "A"/"B") of participant ``p``'s trials in order."""
        return [(int(j), "B" if self.human_b[p, j] else "A") for j in self.order[p]]

    def human_at_a_counts(self) -> list[int]:
        """Per pair, how many participants hear the human at A."""
        return [int(n) for n in (~self.human_b).sum(axis=0)]


def make_design(participants: int, pairs: int, seed: int | None) -> Design:
    """A counterbalanced, shuffled design; ``seed`` None draws a fresh one (logged)."""
    if seed is None:
        seed = secrets.randbits(63)  # as SeedSequence() draws its entropy, in 63 bits
    position_rng, order_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2)
    )
    pi = position_rng.permutation(participants)
    sigma = position_rng.permutation(pairs)
    human_b = (pi[:, None] + sigma[None, :]) % 2 == 1
    order = np.stack([order_rng.permutation(pairs) for _ in range(participants)])
    width = max(2, len(str(participants)))
    ids = tuple(f"P{i + 1:0{width}d}" for i in range(participants))
    return Design(ids, seed, order, human_b)
