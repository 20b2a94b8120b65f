"""D's bound on its feed under an NC program's F(s) (:class:`~poseopt.mpc.scaled_timing.ScaledTiming`).

sd <= the program's lowest F within PROGRAM_LOOKAHEAD intervals at the highest feed of where the
plan (shifted) puts each collocation point: a bound per point that the plan's s decides, so that
D keeps each block's F within what a step moves the plan (checked in the result:
``program_feed_exceeded_m_s``).

Where D must keep up with the feed law (``finish = "duration"``: ``ScaledTiming._on_time``), never
below the law's feed where D is (:meth:`ProgramFeedBound.law_feed_at`), within F there -- D's s
taken as the plan's, but no further ahead of the law than D is now, nor behind it: the
look-ahead's bound is F's lower value up to 2 intervals before a fall and after a rise, where
the law, the fastest motion below F, is faster, so D could not keep up with it (seen on the
bracket at 100 %: 54 infeasible steps where F rises from 50 to 75 mm/s near the end, 20 % more
energy than C).  The plan's s alone is not enough: its tail, extended at a constant feed and
hardly refined by one Newton step, lags behind the law where it speeds up and runs ahead of it
where it slows down (seen: infeasible steps at both on a 0.2 m program).  By position, not by
the law's feed at that time: a D ahead of the law, which its acceleration free of the law's jerk
limit allows, would be let into a block of lower F at the law's feed (seen: 0.16 m/s above F on
the bracket).
"""

from __future__ import annotations

import numpy as np

from poseopt.path.contour import ProgramFeed
from poseopt.path.timing import TimingLaw

PROGRAM_LOOKAHEAD = 2  # intervals at feed_max: how far either side of a point its programmed-feed bound looks


class ProgramFeedBound:
    """The upper bound on D's feed at the collocation points of a horizon."""

    def __init__(self, program_feed: ProgramFeed, law: TimingLaw | None = None) -> None:
        self.program_feed = program_feed
        self.law = law  # the feed law D keeps up with (None: D's timing is free of it)
        self._table: tuple[np.ndarray, np.ndarray] | None = None  # the law's (s, t), see law_feed_at

    def cap(self, s_plan: np.ndarray, reach: float, times: np.ndarray, s_now: float, t0: float) -> np.ndarray:
        """[m/s] the bound at the points the plan puts at ``s_plan`` (at ``times``), ``reach`` [m]
        the look-ahead either side, D at ``s_now`` at ``t0`` (module doc)."""
        cap = self.program_feed.lowest(s_plan - reach, s_plan + reach)
        if self.law is not None:  # (D at the law, LAW_SLACK behind it at most, or ahead)
            s_law = self.law.s(times)
            lead = max(0.0, float(s_now - self.law.s(t0)))  # [m] how far D is ahead of the law now
            at = s_law + np.clip(s_plan - s_law, 0.0, lead)  # where D is: the plan's s, within its lead of the law
            cap = np.maximum(cap, np.minimum(self.law_feed_at(at), self.program_feed.at(at)))
        return cap

    def law_feed_at(self, s: np.ndarray) -> np.ndarray:
        """The law's feed where it is at s: its time there from a table of s(t) every millisecond,
        refined by Newton steps on s(t) = s (exact to rounding where it moves)."""
        law = self.law
        if self._table is None:
            t = np.linspace(0.0, law.duration, int(np.ceil(law.duration / 1e-3)) + 1)
            self._table = (law.s(t), t)
        t = np.interp(s, *self._table)
        for _ in range(3):
            s_t, sd_t, _ = law.evaluate(t)
            moving = sd_t > 1e-9
            t = np.where(moving, t + (s - s_t) / np.where(moving, sd_t, 1.0), t)
        return law.evaluate(np.clip(t, 0.0, law.duration))[1]


__all__ = ["PROGRAM_LOOKAHEAD", "ProgramFeedBound"]
