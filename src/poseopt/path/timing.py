"""Timing laws s(t) with their first two derivatives (eq. 3.1-3.3)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
