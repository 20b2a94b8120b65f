"""Method C's task: the timing law fixed (the reference's ramped feed)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from poseopt.ik.common import IKTerms
from poseopt.mpc.guesses import extend_last_interval, holding_torques, ik_states
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw

if TYPE_CHECKING:
    from poseopt.ocp.horizon_nlp import HorizonNLP


class FixedTiming:
    """What the loop needs to know about a task whose timing law is fixed (method C).

    Each step's parameters: the references r(s(t)) (p(s(t)) for a TCP task) at the horizon's
    collocation points, the path
    time left after the horizon; its bounds: rest from ``rest_after`` past the path's end on (in
    ``end_pose`` where one is given: ``cyclic``).  The path is done at T = the timing law's duration.
    """

    def __init__(
        self, nlp: HorizonNLP, path: ReferencePath, timing: TimingLaw, end_pose: np.ndarray | None = None
    ) -> None:
        self.nlp, self.path, self.timing, self.end_pose = nlp, path, timing, end_pose
        settings = nlp.settings
        self.max_steps = int(np.ceil(timing.duration / settings.h - 1e-9)) + int(
            np.ceil(settings.settle_limit / settings.h - 1e-9)
        )
        self.rest_from = timing.duration + settings.rest_after  # [s] rest required from then on

    def relax(self, t0: float) -> bool:
        """Where rest by ``rest_from`` makes a step infeasible, require it later ("let it settle"),
        by a quarter horizon at a time, up to ``settle_limit`` after the path's end."""
        settings = self.nlp.settings
        horizon_end = t0 + self.nlp.N * settings.h
        latest = self.timing.duration + settings.settle_limit
        if self.rest_from > horizon_end or self.rest_from >= latest or settings.formulation == "paper":
            return False  # rest is not what this step is asked for
        self.rest_from = min(latest, self.rest_from + max(settings.h, 0.25 * self.nlp.N * settings.h))
        return True

    def _references(self, t0: float) -> np.ndarray:
        nlp = self.nlp
        return self.path.reference(self.timing.s(nlp.collocation_times(t0).ravel())).reshape(nlp.N, nlp.d, -1)

    def step(self, x: np.ndarray, t0: float, u_prev: np.ndarray, plan: np.ndarray | None):
        nlp, end = self.nlp, self.timing.duration
        p = nlp.parameters(
            x,
            self._references(t0),
            end - (t0 + nlp.N * nlp.settings.h),
            u_prev,
            after_end=nlp.after_end(t0, self.rest_from),
            home=self.end_pose,
            return_time=end - (t0 + nlp.N * nlp.settings.h),  # (the path's time left after the horizon)
        )
        lbx, ubx = nlp.bounds(t0, self.rest_from, self.end_pose)
        return p, lbx, ubx

    def cold_guess(self, terms: IKTerms, x: np.ndarray, t0: float) -> np.ndarray:
        nlp = self.nlp
        q, qd = ik_states(nlp, terms, x, self._references(t0), t0)
        return nlp.pack(np.concatenate([q, qd], axis=2), holding_torques(nlp, q))

    def extend(self, terms: IKTerms, plan: np.ndarray, t0: float) -> np.ndarray:
        """The shifted plan with its new last interval on the path (see :func:`extend_last_interval`)."""
        return extend_last_interval(self.nlp, terms, plan, lambda xs: self._references(t0)[-1])

    def path_done(self, x: np.ndarray, t: float) -> bool:
        return t >= self.timing.duration - 1e-9

    def ends_within(self, t0: float) -> bool:
        """Rest is required at one of the horizon's interval boundaries (never in the ``paper``
        formulation, which gets no rest bounds)."""
        if self.nlp.settings.formulation == "paper":
            return False
        return bool(np.any(self.nlp.collocation_times(t0)[:, -1] >= self.rest_from - 1e-12))

    def fixes_end(self, x: np.ndarray, plan: np.ndarray) -> bool:
        """Never: the end time is the timing law's (no plan decides it)."""
        return False

    def rest_control(self, x: np.ndarray) -> np.ndarray:
        """The control that holds the robot at rest: tau = -g(q)."""
        return -np.asarray(self.nlp.robot.gravity(x[: self.nlp.n])).ravel()

    def speeds(self, x: np.ndarray) -> np.ndarray:
        """Everything that must be zero at rest: the joint velocities."""
        return x[self.nlp.n : 2 * self.nlp.n]

    def applied(self, states: np.ndarray, controls: np.ndarray, t: float) -> str:
        """Told of every applied interval; a reason to stop the run early, or "" (never, here)."""
        return ""


__all__ = ["FixedTiming"]
