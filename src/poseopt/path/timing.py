"""Timing laws s(t) with their first two derivatives (eq. 3.1-3.3), and the registry of them.

A timing law is selected by ``[timing] law`` (default ``"ramped"``); its options are the other
``[timing]`` keys, declared as settings (``config/settings.py``) and checked by the loader.  A new
law is one options class with a ``build(path)`` method, and one entry of :data:`TIMING_LAWS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from poseopt.config.settings import setting
from poseopt.errors import ScenarioError


class TimingLaw(Protocol):
    """s(t) on [0, duration] from rest at s = 0 to rest at s = length."""

    length: float  # L [m]
    duration: float  # T [s]

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, sd, sdd) at times t; at rest at the path's ends before 0 and after T."""
        ...

    def s(self, t: np.ndarray | float) -> np.ndarray:
        """s(t) alone."""
        ...

    def motion_envelope(self, t: np.ndarray | float) -> np.ndarray:
        """0 where the path starts and ends at rest, rising (at least C^1) to 1 once the start is
        ramped up, falling back to 0 by the end: what a motion beside the path (B's nullspace
        motion) is scaled by, so that it too starts and ends at rest."""
        ...


@dataclass(frozen=True)
class RampedFeed:
    """The spec's reference timing law: rest -> ramp -> constant feed -> ramp -> rest.

    Each ramp is the quintic s(tau) that meets s = s' = s'' = 0 at its start and the feed
    v with zero acceleration at its end, covering v·T_r/2; the unique such quintic has a zero
    fifth-order term: s = v T_r (tau^3 - tau^4/2), tau = t/T_r, so sd = v (3 tau^2 - 2 tau^3)
    and s is C^2 everywhere.  The feed is v = L / (T - T_r).  Past T the law holds s = L.
    """

    length: float  # L [m]
    duration: float  # T [s]
    ramp: float  # T_r [s], each ramp

    def __post_init__(self) -> None:
        if not (self.length > 0 and self.ramp > 0 and self.duration >= 2 * self.ramp):
            raise ValueError("need length > 0, ramp > 0 and duration >= 2 ramp")

    @property
    def feed(self) -> float:
        """The constant feed rate v [m/s]."""
        return self.length / (self.duration - self.ramp)

    def _ramp_up(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = t / self.ramp
        v = self.feed
        return (
            v * self.ramp * (tau**3 - 0.5 * tau**4),
            v * (3 * tau**2 - 2 * tau**3),
            v / self.ramp * (6 * tau - 6 * tau**2),
        )

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, sd, sdd) at times t; before 0 and after T the path is at rest at its ends."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        v, tr, big_t = self.feed, self.ramp, self.duration
        up = self._ramp_up(np.minimum(t, tr))
        down = self._ramp_up(np.clip(big_t - t, 0.0, tr))
        s = np.where(t <= tr, up[0], np.where(t >= big_t - tr, self.length - down[0], v * tr / 2 + v * (t - tr)))
        sd = np.where(t <= tr, up[1], np.where(t >= big_t - tr, down[1], v))
        sdd = np.where(t <= tr, up[2], np.where(t >= big_t - tr, -down[2], 0.0))
        return s, sd, sdd

    def s(self, t: np.ndarray | float) -> np.ndarray:
        return self.evaluate(t)[0]

    def motion_envelope(self, t: np.ndarray | float) -> np.ndarray:
        """sd(t) / v: the ramps' own shape, 3 tau^2 - 2 tau^3 (C^1, and flat at both ends)."""
        return self.evaluate(t)[1] / self.feed


@dataclass(frozen=True)
class RampedOptions:
    """``[timing] law = "ramped"``: the constant feed with quintic ramps over ``duration``."""

    duration: float = setting(unit="s", gt=0.0, doc="total duration, ramps included")
    ramp: float = setting(1.0, "s", gt=0.0, doc="each quintic ramp")

    def problem(self, path=None) -> tuple[str, str] | None:
        """(field, message) if the options do not fit together, else None."""
        if self.duration < 2 * self.ramp:
            return "duration", f"must be >= 2 ramps = {2 * self.ramp:g} s, got {self.duration:g}"
        return None

    def build(self, path) -> RampedFeed:
        return RampedFeed(length=path.length, duration=self.duration, ramp=self.ramp)


@dataclass(frozen=True)
class FeedOptions:
    """``[timing] law = "feed"``: the program's feeds, slowed by curvature, jerk-limited (path/feed.py)."""

    max_acceleration: float = setting(1.0, "m/s^2", gt=0.0, doc="path acceleration limit, centripetal and along")
    max_jerk: float = setting(10.0, "m/s^3", gt=0.0, doc="path jerk limit of feed changes")
    rapid_feed: float = setting(0.4, "m/s", gt=0.0, doc="the feed of G0 moves")
    feed: float | None = setting(None, "m/s", gt=0.0, doc="the feed where the path programs none (unset: an error)")
    feed_override: float = setting(
        1.0, ge=0.01, le=2.0, doc="the control's feed override: every cutting feed (not G0) times this"
    )

    def problem(self, path=None) -> tuple[str, str] | None:
        """(field, message) where a path segment has no feed and ``feed`` is unset."""
        if path is None or self.feed is not None:
            return None
        missing = [g for g in path.layout.segments if g.origin.feed is None and not g.origin.rapid]
        if not missing:
            return None
        if path.layout.kind == "gcode":
            raise ScenarioError(
                path.source,
                missing[0].origin.where.split(" / ")[0],
                'a cutting move without a feed (no F word before it): law = "feed" needs the program\'s F, '
                "or [timing] feed",
            )
        return "feed", f'law = "feed" needs a feed [m/s] > 0: the {path.layout.kind} path programs none'

    def build(self, path):
        from poseopt.path.feed import FeedLaw

        feeds = path.layout.feeds(self.rapid_feed, self.feed_override)
        if self.feed is not None:
            feeds = np.where(np.isnan(feeds), self.feed_override * self.feed, feeds)
        return FeedLaw.plan(path, feeds, self.max_acceleration, self.max_jerk)


TIMING_LAWS: dict[str, type] = {"ramped": RampedOptions, "feed": FeedOptions}  # [timing] law -> its options class

__all__ = ["TIMING_LAWS", "FeedOptions", "RampedFeed", "RampedOptions", "TimingLaw"]
