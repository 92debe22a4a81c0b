"""The RSS monitor and the certified pair barrier as one monitor of highway-env's meta-actions,
their margins from one rollout of the ego per candidate (one compiled call).

Two modes, by what the certified pair barrier
(:class:`~shield.highway.pair_barrier.HighwayPairBarrierMonitor`) does with RSS's
(:class:`~shield.highway.monitor.HighwayRSSMonitor`):

- ``beside`` (``highway-learned``): ``rss_ahead``, ``rss_behind``, ``road`` and
  ``pair_barrier``, a meta-action safe when all four hold: exactly the two monitors' margins,
  side by side.
- ``instead`` (``highway-learned-instead``): ``pair_barrier``, ``boxes_ahead``, ``rss_behind``
  and ``road``: the certificate replaces RSS's rule for the vehicles ahead.

What replaces what in ``instead``. RSS's ``rss_ahead`` is, per vehicle ahead now, the least of
two checks: (1) the distance between the boxes at every simulation step of the period, the other
in RSS's worst case (braking at its hardest, 6 m/s^2, laterally anywhere between where it is and
where its lateral speed takes it, merging into the target lane from beyond it), and (2) the RSS
situation margin ``max(lon, lat)`` at the period's end, the distances RSS's response times and
braking rules call safe from there on. The certificate replaces (2)'s longitudinal rule: for
every vehicle ahead in lateral conflict after the period (``lat < 0``, RSS's lateral rule at the
period's end), the pair at the period's end, at the worst corner of its reachable set, lies in
the certified ``{B >= 0}``, from which the safety controller's held braking (6 m/s^2, what
drives when no meta-action is safe) keeps the ego ``GAP_MIN`` clear whatever the other does
(braking up to 6 m/s^2); a vehicle with ``lat >= 0`` is laterally safe, as in (2)
(:mod:`~shield.highway.pair_barrier` says why that is sound). Check (1) stays, as
``boxes_ahead`` (m, > 0: the boxes never meet): the certificate speaks of the time after the
period only, so the ego's own path through the period (speeding up, a lane change) must not
touch a box on the way.

Why the other RSS margins are still needed: the certificate's pair has the ego behind the
other; it says nothing about ``rss_behind`` (a vehicle behind, for the candidates that move the
ego towards another lane: cutting in front of one is the ego's doing) nor about ``road`` (the
road's edges). In ``beside``, a vehicle ahead in lateral conflict after the period must be safe
by both longitudinal rules, RSS's and the certificate's, and one out of it by RSS's lateral rule
alone, which both monitors then share: so ``highway-learned`` is more cautious than
``highway-discrete`` only where the certificate's safe set misses states RSS's longitudinal
rule calls safe (each keeps about 95 % of the exact safe set of the following pair:
``benchmarks/following_kernel.py``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from controllers.highway.scene import Scene

from .kernel_call import COMPUTED
from .monitor import CompiledCandidateMonitor, HighwayRSSMonitor
from .pair_barrier import HighwayPairBarrierMonitor

Mode = Literal["beside", "instead"]
MODES: dict[str, tuple[str, ...]] = {
    "beside": ("rss_ahead", "rss_behind", "road", "pair_barrier"),
    "instead": ("pair_barrier", "boxes_ahead", "rss_behind", "road"),
}


class HighwayLearnedMonitor(CompiledCandidateMonitor):
    """The margins of every candidate meta-action under RSS and the certified pair barrier, in
    ``mode`` (module docstring), metres, ``>= 0`` safe.

    Args:
        rss_monitor: the highway RSS monitor (its law and parameters).
        pair_monitor: the certified pair barrier, built on ``rss_monitor``
            (``HighwayPairBarrierMonitor(rss_monitor)``).
        mode: ``"beside"`` or ``"instead"``.
        compiled: use the compiled kernel (``_rss_margins.margins``, the same computation as
            the two monitors' numpy paths).

    Attributes:
        evidence: the pair barrier's certificate summary.
    """

    def __init__(
        self,
        rss_monitor: HighwayRSSMonitor,
        pair_monitor: HighwayPairBarrierMonitor,
        mode: Mode = "beside",
        compiled: bool = True,
    ) -> None:
        if mode not in MODES:
            raise ValueError(
                f"mode must be 'beside' (the pair barrier beside RSS) or 'instead' (in place of "
                f"RSS's rule for the vehicles ahead), got {mode!r}"
            )
        if getattr(pair_monitor, "rss_monitor", None) is not rss_monitor:
            raise ValueError(
                "the pair barrier must roll out the ego with the same RSS monitor: pass "
                "HighwayPairBarrierMonitor(rss_monitor)"
            )
        self.rss_monitor, self.pair, self.mode = rss_monitor, pair_monitor, mode
        self.names = MODES[mode]
        self.evidence = pair_monitor.evidence
        self._order = [COMPUTED.index(name) for name in self.names]
        usable = (
            compiled
            and isinstance(pair_monitor, HighwayPairBarrierMonitor)
            and pair_monitor.compiled
            and rss_monitor.compiled
        )
        super().__init__(rss_monitor._kinds, pair_monitor.kernel_parameters if usable else None)

    def _numpy_margins(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """``(N, 4)``: the margins where the compiled kernel cannot serve (the pair barrier's
        own call beside RSS's numpy margins)."""
        return self._combined(state, candidates, self.pair.candidate_margins)

    def _margins_python(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The margins from the two monitors' numpy paths: the reference the compiled kernel is
        tested against."""
        return self._combined(state, candidates, self.pair._margins_python)

    def _combined(self, state: np.ndarray, candidates: np.ndarray, pair_margins) -> np.ndarray:
        """The RSS monitor's numpy margins beside ``pair_margins(state, candidates)``, in
        :attr:`names` order."""
        scene = Scene.from_state(state)
        rss = self.rss_monitor
        values = rss._margins_python(scene, candidates, rss.targets(scene, candidates))
        return np.hstack([values, pair_margins(state, candidates)])[:, self._order]
