"""How much of a reference set a candidate set covers, by uniform sampling of a box: the
fraction of the reference's volume that the candidate holds, with its Wilson score interval,
and the candidate's samples outside the reference (none, for a candidate that should lie in
it, such as a certified safe set inside the viability kernel)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .sets import Box

Membership = Callable[[np.ndarray], np.ndarray]  # points (N, n) -> bool (N,)


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (``z = 1.96``: 95 %); ``(0, 1)`` for
    no trials."""
    if not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials, got {successes} of {trials}")
    if trials == 0:
        return 0.0, 1.0
    p, z2 = successes / trials, z * z
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = z / (1 + z2 / trials) * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials))
    # the ends are exact at p = 0 and p = 1 (the formula's round-off would miss them)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True)
class Coverage:
    """A sampling estimate of the candidate's share of the reference set.

    Attributes:
        samples: the uniform points drawn in the box.
        reference: how many lay in the reference set.
        covered: how many of those lay in the candidate set too.
        outside: how many lay in the candidate set but not in the reference set.
    """

    samples: int
    reference: int
    covered: int
    outside: int

    @property
    def fraction(self) -> float:
        """``covered / reference``: the estimated share of the reference's volume."""
        return self.covered / self.reference if self.reference else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        """The 95 % Wilson interval of :attr:`fraction`."""
        return wilson_interval(self.covered, self.reference)


def coverage(
    candidate: Membership, reference: Membership, box: Box, samples: int, seed: int = 0
) -> Coverage:
    """Draw ``samples`` uniform points of ``box`` (seeded) and count them (:class:`Coverage`)."""
    if samples < 1:
        raise ValueError(f"need at least one sample, got {samples}")
    points = box.sample(samples, np.random.default_rng(seed))
    inside, held = np.asarray(reference(points), bool), np.asarray(candidate(points), bool)
    return Coverage(
        samples, int(inside.sum()), int((inside & held).sum()), int((held & ~inside).sum())
    )
