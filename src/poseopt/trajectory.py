"""The one result type every method returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

UNFINISHED = ("interrupted", "failed")  # the statuses of a run that stopped before its end


def run_status(interrupted: bool, degraded: bool, failed: str = "") -> str:
    """``summary.json``'s ``status``: "failed" (the solver stopped the run early: see ``failure``),
    "interrupted" (Ctrl-C), both covering what was done before; "degraded" (some step or sample
    did not converge or applied a fallback: see ``solver_status``); or "ok"."""
    return "failed" if failed else "interrupted" if interrupted else "degraded" if degraded else "ok"


@dataclass
class Trajectory:
    """Joint motion on a time grid, with the path parameter it follows.

    Rows are samples.  ``weights`` are quadrature weights for integrals over the task,
    sum(w_i f(t_i)) ~ integral of f dt; sampled methods use the trapezoidal rule, collocation
    methods their own quadrature.  ``sample`` evaluates the motion between the rows: cubic
    Hermite interpolation of (q, qd) and (s, sd) here; collocation methods override it with their
    interval polynomials.
    """

    method: str
    joint_names: list[str]
    t: np.ndarray  # (N,) [s]
    s: np.ndarray  # (N,) path parameter, arc length [m]
    sd: np.ndarray  # (N,) [m/s]
    q: np.ndarray  # (N, n)
    qd: np.ndarray  # (N, n)
    qdd: np.ndarray  # (N, n)
    tau: np.ndarray  # (N, n) joint torque applied at the sample [N m] / [N]
    weights: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)  # solver facts for the summary

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def quadrature_weights(self) -> np.ndarray:
        if self.weights is not None:
            return self.weights
        dt = np.diff(self.t)
        w = np.zeros_like(self.t)
        w[:-1] += dt / 2
        w[1:] += dt / 2
        return w

    def dense_times(self, per_interval: int = 10) -> np.ndarray:
        """Every sample plus ``per_interval - 1`` equally spaced times inside each interval."""
        frac = np.arange(per_interval) / per_interval
        inner = (self.t[:-1, None] + np.diff(self.t)[:, None] * frac[None, :]).ravel()
        return np.append(inner, self.t[-1])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, s) at arbitrary times inside the trajectory."""
        q = CubicHermiteSpline(self.t, self.q, self.qd, axis=0)(t)
        s = CubicHermiteSpline(self.t, self.s, self.sd)(t)
        return q, s


@dataclass
class CollocationTrajectory(Trajectory):
    """A collocation result: rows at t_0 and every collocation point, plus each interval's polynomials.

    ``states[k]`` holds the d + 1 state values [q, qd] (sMPPO: [q, qd, s, sd]) of interval k
    (tau_0 = 0, then the collocation points), ``h`` the interval length; ``sample`` evaluates the Lagrange polynomials,
    so the tracking error can be checked between the collocation points (paper Fig. 7).
    ``path_parameter`` gives s(t) exactly where the timing law is fixed (method C); without it, s
    comes from the states' polynomial where s is a state (method D).
    """

    states: np.ndarray | None = None  # (K, d+1, 2n)
    h: float = 0.0
    colloc: Any = None  # methods.collocation.Collocation
    path_parameter: Any = None  # callable t -> s, or None to interpolate the rows

    def dense_times(self, per_interval: int = 10) -> np.ndarray:
        k = np.arange(len(self.states))[:, None]
        frac = np.arange(per_interval)[None, :] / per_interval
        return np.append((self.t[0] + (k + frac) * self.h).ravel(), self.t[0] + len(self.states) * self.h)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t, float)
        k = np.clip(np.floor((t - self.t[0]) / self.h + 1e-12).astype(int), 0, len(self.states) - 1)
        tau = (t - self.t[0]) / self.h - k
        weights = self.colloc.state_weights(tau)  # (len(t), d+1)
        n = self.q.shape[1]
        q = np.einsum("tr,trx->tx", weights, self.states[k][:, :, :n])
        if self.path_parameter is not None:  # a fixed timing law
            s = self.path_parameter(t)
        elif self.states.shape[2] > 2 * n:  # s is a collocated state (sMPPO): its polynomial
            s = np.einsum("tr,tr->t", weights, self.states[k][:, :, 2 * n])
        else:
            s = np.interp(t, self.t, self.s)
        return q, s
