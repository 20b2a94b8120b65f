"""The program's own feed as a timing law: a CNC's look-ahead, jerk-limited (``law = "feed"``).

The path is cut into zones (its segments; curves without constant curvature in pieces of at most
5 mm; neighbours with the same limit merged).  Each zone has a feed limit: its programmed F (G0
moves at ``rapid_feed``) and sqrt(max_acceleration / kappa_max), so that the centripetal
acceleration v^2 kappa stays within ``max_acceleration`` (kappa_max exact, of the spline the
methods follow).  Feed changes are jerk-limited S-curves (constant jerk +-J, the
acceleration never above A, zero acceleration where each change starts and ends), so the
tangential acceleration and jerk are bounded; the junction feeds between zones come from a
forward and a backward pass (each zone long enough to change from the feed at its start to the
one at its end), and inside a zone the feed rises as high as the zone's length allows, cruises,
and falls.  The law is exact piecewise cubic s(t): s, sd, sdd continuous, the jerk piecewise
constant.  The acceleration-and-jerk phases meet at zone junctions with a = 0; a CNC that blends
feed changes across junctions is faster; this one is never above a limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from poseopt.path.geometry import Arc, Line, Trimmed

ZONE_MAX = 0.005  # [m] longest zone on a curve of varying curvature
MIN_FEED = 1e-4  # [m/s] a zone's limit is never below this (a sharp unblended corner nearly stops)


def ramp_time(dv: float, a_max: float, j_max: float) -> float:
    """Duration of a jerk-limited feed change by |dv| that starts and ends at zero acceleration."""
    dv = abs(dv)
    if dv >= a_max * a_max / j_max:
        return dv / a_max + a_max / j_max
    return 2.0 * math.sqrt(dv / j_max)


def ramp_distance(v0: float, v1: float, a_max: float, j_max: float) -> float:
    """Path length of that change (its feed is point-symmetric about its middle: mean feed x time)."""
    return 0.5 * (v0 + v1) * ramp_time(v1 - v0, a_max, j_max)


def reach(v0: float, length: float, limit: float, a_max: float, j_max: float) -> float:
    """The highest feed <= limit that a change from v0 reaches within ``length``."""
    if ramp_distance(v0, limit, a_max, j_max) <= length:
        return limit
    lo, hi = min(v0, limit), limit
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ramp_distance(v0, mid, a_max, j_max) <= length else (lo, mid)
    return lo


def _ramp_phases(v0: float, v1: float, a_max: float, j_max: float) -> list[tuple[float, float]]:
    """(duration, jerk) phases of the change from v0 to v1."""
    dv = v1 - v0
    if abs(dv) < 1e-15:
        return []
    sign = 1.0 if dv > 0 else -1.0
    if abs(dv) >= a_max * a_max / j_max:
        t_j = a_max / j_max
        return [(t_j, sign * j_max), (abs(dv) / a_max - t_j, 0.0), (t_j, -sign * j_max)]
    t_j = math.sqrt(abs(dv) / j_max)
    return [(t_j, sign * j_max), (t_j, -sign * j_max)]


def zone_limits(path, feeds: np.ndarray, a_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(zone starts [m], zone lengths [m], zone feed limits [m/s]) along the path."""
    layout = path.layout
    bounds, feed_of = [], []
    for i, seg in enumerate(layout.segments):
        start = float(layout.starts[i])
        exact = isinstance(seg, (Line, Arc)) or (isinstance(seg, Trimmed) and isinstance(seg.base, (Line, Arc)))
        parts = 1 if exact else max(1, int(math.ceil(seg.length / ZONE_MAX)))
        for k in range(parts):
            bounds.append(start + seg.length * k / parts)
            feed_of.append(feeds[i])
    bounds.append(path.length)
    edges = np.asarray(bounds)
    limit = np.empty(len(feed_of))
    # The cubic spline's d^2p/ds^2 is linear between its knots, so its norm (convex there) peaks at a
    # knot or a zone edge: the largest curvature in each zone is exact from those.
    knots = np.unique(path.spline.t)
    kappa_knots = np.linalg.norm(path.curvature_vector(knots), axis=1)
    kappa_edges = np.linalg.norm(path.curvature_vector(edges), axis=1)
    for z in range(len(feed_of)):
        inside = kappa_knots[(knots > edges[z]) & (knots < edges[z + 1])]
        kappa = max(float(kappa_edges[z]), float(kappa_edges[z + 1]), float(np.max(inside, initial=0.0)))
        limit[z] = max(MIN_FEED, min(feed_of[z], math.sqrt(a_max / kappa) if kappa > 0 else math.inf))
    keep = np.concatenate([[True], np.abs(np.diff(limit)) > 1e-12])  # merge neighbours of equal limit
    starts = edges[:-1][keep]
    lengths = np.diff(np.append(starts, path.length))
    return starts, lengths, limit[keep]


@dataclass(frozen=True)
class FeedLaw:
    """s(t) of the look-ahead feed: piecewise constant jerk from rest to rest."""

    length: float  # L [m]
    phase_t: np.ndarray  # start time of each constant-jerk phase [s]
    phase_state: np.ndarray  # (s, sd, sdd) at each phase start
    phase_jerk: np.ndarray  # jerk in each phase [m/s^3]
    duration: float  # T [s]
    zone_starts: np.ndarray  # [m]
    zone_limits: np.ndarray  # feed limit of each zone [m/s]
    junction_feeds: np.ndarray  # the feed where each zone starts and ends (n + 1; 0 at both ends) [m/s]
    zone_durations: np.ndarray  # time in each zone [s]
    programmed: np.ndarray  # the programmed feed of each zone [m/s] (for the figure)
    max_acceleration: float
    max_jerk: float
    ramp: float  # the first feed change's duration [s] (what the motion envelope rises over)
    ramp_down: float  # the last one's [s]

    @classmethod
    def plan(cls, path, feeds: np.ndarray, a_max: float, j_max: float) -> FeedLaw:
        starts, lengths, limits = zone_limits(path, feeds, a_max)
        programmed = feeds[path.layout.segment_at(starts)]
        n = len(lengths)
        w = np.zeros(n + 1)  # junction feeds; at rest at both ends
        for j in range(n - 1):
            w[j + 1] = min(limits[j], limits[j + 1], reach(w[j], lengths[j], limits[j], a_max, j_max))
        for j in range(n - 1, 0, -1):
            w[j] = min(w[j], reach(w[j + 1], lengths[j], limits[j], a_max, j_max))
        phases: list[tuple[float, float]] = []
        durations = np.zeros(n)
        for j in range(n):
            first = len(phases)
            v0, v1, length, limit = w[j], w[j + 1], lengths[j], limits[j]
            lo, hi = max(v0, v1), limit
            if ramp_distance(v0, hi, a_max, j_max) + ramp_distance(hi, v1, a_max, j_max) <= length:
                lo = hi
            for _ in range(80):
                if hi - lo < 1e-13:
                    break
                mid = 0.5 * (lo + hi)
                fits = ramp_distance(v0, mid, a_max, j_max) + ramp_distance(mid, v1, a_max, j_max) <= length
                lo, hi = (mid, hi) if fits else (lo, mid)
            peak = lo
            cruise = length - ramp_distance(v0, peak, a_max, j_max) - ramp_distance(peak, v1, a_max, j_max)
            phases += _ramp_phases(v0, peak, a_max, j_max)
            if cruise > 0:
                phases.append((cruise / peak, 0.0))
            phases += _ramp_phases(peak, v1, a_max, j_max)
            durations[j] = sum(d for d, _ in phases[first:])
        phases = [(d, j) for d, j in phases if d > 0]
        t, state = [0.0], [np.zeros(3)]
        for d, jerk in phases:
            s0, v0, a0 = state[-1]
            state.append(
                np.array(
                    [s0 + v0 * d + a0 * d * d / 2 + jerk * d**3 / 6, v0 + a0 * d + jerk * d * d / 2, a0 + jerk * d]
                )
            )
            t.append(t[-1] + d)
        times, states = np.asarray(t), np.asarray(state)
        moving = states[:, 1] > 1e-9 * max(float(limits.max()), 1e-300)
        still = np.nonzero((np.abs(states[:, 2]) < 1e-9 * a_max) & moving)[0]  # a = 0 while moving
        ramp_up = float(times[still[0]]) if len(still) else 0.5 * t[-1]
        ramp_down = float(t[-1] - times[still[-1]]) if len(still) else 0.5 * t[-1]
        return cls(
            length=path.length,
            phase_t=np.asarray(t[:-1]),
            phase_state=np.asarray(state[:-1]),
            phase_jerk=np.asarray([j for _, j in phases]),
            duration=float(t[-1]),
            zone_starts=starts,
            zone_limits=limits,
            junction_feeds=w,
            zone_durations=durations,
            programmed=programmed,
            max_acceleration=a_max,
            max_jerk=j_max,
            ramp=min(ramp_up, 0.5 * t[-1]) if ramp_up > 0 else 0.5 * t[-1],
            ramp_down=min(ramp_down, 0.5 * t[-1]) if ramp_down > 0 else 0.5 * t[-1],
        )

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, sd, sdd) at times t; at rest at the path's ends before 0 and after T."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.phase_t, t, side="right") - 1, 0, len(self.phase_t) - 1)
        tau = t - self.phase_t[i]
        s0, v0, a0 = np.moveaxis(self.phase_state[i], -1, 0)  # (any shape of t)
        jerk = self.phase_jerk[i]
        s = s0 + v0 * tau + a0 * tau**2 / 2 + jerk * tau**3 / 6
        sd = v0 + a0 * tau + jerk * tau**2 / 2
        sdd = a0 + jerk * tau
        end = t >= self.duration
        return np.where(end, self.length, np.minimum(s, self.length)), np.where(end, 0.0, sd), np.where(end, 0.0, sdd)

    def s(self, t: np.ndarray | float) -> np.ndarray:
        return self.evaluate(t)[0]

    @property
    def feed(self) -> float:
        """The highest planned feed [m/s]."""
        return float(np.max(self.phase_state[:, 1], initial=0.0))

    def motion_envelope(self, t: np.ndarray | float) -> np.ndarray:
        """A C^1 smoothstep from 0 to 1 over the first feed change, back to 0 over the last."""
        t = np.asarray(t, float)
        up = np.clip(t / self.ramp, 0.0, 1.0)
        down = np.clip((self.duration - t) / self.ramp_down, 0.0, 1.0)
        x = np.minimum(up, down)
        return 3 * x**2 - 2 * x**3


__all__ = ["FeedLaw", "ramp_distance", "ramp_time", "reach", "zone_limits"]
