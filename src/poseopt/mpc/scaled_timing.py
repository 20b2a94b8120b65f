"""Method D's task: the timing law optimised too (paper Sect. 6, eq. 6.1-6.10).

The horizon NLP is MPPO's (:func:`~poseopt.ocp.transcription.build_horizon_nlp` with the path): the
path parameter s and the feed sd are collocated states, the path acceleration sdd one more
control, the servo constraint is p(s(t)) = h(q(t)) at the same points as in C's formulations,
0 <= feed_min <= sd <= feed_max, and the cost is the drive energy minus lambda * sd^2 (eq. 6.10
prints s(t)^2, which would reward being far along the path rather than moving: with s^2 the same
reward is earned by standing still at the end of the path as by moving).

What the horizon's end is worth (:class:`ScaledTiming`): a 1.6 s horizon sees nothing of the task
after it, so with a small lambda the cheapest plan is to stand still -- holding costs the same
wherever the robot stands, and the horizon never sees that the task then never ends.  The
terminal cost therefore values the path left after the horizon: each metre of it costs at least
the holding power for the time it takes at the highest feed, P_hold(q) / feed_max [J/m], or the
drive losses per metre of path so far where that is more (or the scenario's ``progress_weight``).
That is not always enough: where moving on needs a reconfiguration (the elbow at its limit, the
hexapod at the end of its travel, near the end of a closed contour) the horizon's cheapest plan
can still be to hover, a local optimum that a rounding difference decides.  So a feed below 1 mm/s
for PUSH_AFTER (0.5 s) short of the end makes the next quarter horizon move on along the path at
PUSH_FEED (20 mm/s) at least, from its first interval on (:meth:`ScaledTiming._push`: bounds on s
at the intervals' ends, capped short of the end), until the feed is up again; a run that still
stays below 1 mm/s for ``stall_time`` seconds is stopped and says so (status "degraded",
``stopped``).

The end time: once a plan is at the end (within ARRIVE_TOL) for the last quarter of its horizon
-- or reaches it by its horizon's end while the robot is within NEAR_END of it -- the end of that
horizon becomes a fixed end time: from it on, s = L and every joint at rest at the interval
boundaries (a plan that meets it still meets it shifted; rest bounds at an arrival time predicted
anew at each step stop the robot short of the end, and rest required only at the receding
horizon's end lets the nullspace motion go on for ever).  From then on (docs/method-d.md): the
hold time ends, and with the paper's objective the stored-energy credit too, as in C's last
horizons; the feed is no longer rewarded (for a fixed distance in a fixed time the reward only
favours stop-and-go); with the paper's objective only the losses count after the end time (as in
C); and from the end time, or from when the path is done if earlier, s = L and sd = 0 follow from
sdd = 0 (left free, their bounds and s' = sd are all active at once; fixed by bounds, the
collocation equations of s would be equations in fixed variables only).  With ``cyclic`` the end
time -- rest in the start pose -- lies the way back after the path's end, and the way back is
weighted from the path's end on (:meth:`ScaledTiming._return_time`).  The duration is a result:
the run ends when the path is done and the robot at rest.

``finish = "duration"`` (a ``deadline``): the end time is the scenario's duration, fixed from the
first step and never relaxed; no feed or progress reward (finishing early saves nothing), the
holding power counts until the deadline as in C, and :meth:`ScaledTiming._on_time` keeps the
rest of the path doable by then; a robot that waits is not a stall there.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from poseopt.config.settings import SMPPOSettings
from poseopt.ik.common import IKTerms
from poseopt.mpc.guesses import extend_last_interval, holding_torques, ik_states
from poseopt.mpc.program_feed_bound import PROGRAM_LOOKAHEAD, ProgramFeedBound
from poseopt.mpc.task import interval_energy
from poseopt.path.contour import ProgramFeed
from poseopt.path.spline import ReferencePath
from poseopt.path.timing import TimingLaw

if TYPE_CHECKING:
    from poseopt.ocp.horizon_nlp import HorizonNLP

END_TOL = 1e-6  # [m] s within this of L counts as the path's end
ARRIVE_TOL = 1e-4  # [m] a plan this close to L for the last quarter of its horizon has arrived: the end
# time is fixed (and the bounds then close the gap). The progress term's pull on the last micrometres
# is below IPOPT's tolerance: on the reference a plan crept the last 40 um in 3 s and never got within END_TOL
NEAR_END = 1e-3  # [m] a robot this close to L whose plan reaches L (within ARRIVE_TOL) by its horizon's end has
# arrived too: otherwise each plan arrives at its own horizon's end, the next one a step later (the costs
# do not care when within the horizon the last millimetre is done; seen on the reference with the
# "insert" warm start: 0.4 mm crept in 3 s at 0.1 mm/s, the plans at L - 2 um at their ends, until the stall rule)
PATH_SLACK = (
    1e-3  # [m] s <= L + this where s = L follows from the collocation equations (the path holds its end point beyond L)
)
ON_TIME_FEED = 0.8  # finish = "duration": the path left must be doable at this share of feed_max
PUSH_AFTER = 0.5  # [s] a feed below STALL_FEED this long short of the end: the horizon must move on
PUSH_FEED = 0.02  # [m/s] ... at this feed at least (``ScaledTiming._push``)
STALL_FEED = 1e-3  # [m/s] a feed below this for stall_time seconds, short of the end, is a stall
LAW_SLACK = 1e-4  # [m] finish = "duration" under the program's feed: D at most this far behind the feed law
MIN_TRAVEL = 0.05  # [m] the loss per metre so far counts from this much path on


class ScaledTiming:
    """What the receding-horizon loop needs to know about a task whose timing law is optimised."""

    def __init__(
        self,
        nlp: HorizonNLP,
        path: ReferencePath,
        settings: SMPPOSettings,
        end_pose: np.ndarray | None = None,
        program_feed: ProgramFeed | None = None,
        start_law: TimingLaw | None = None,
        deadline: float | None = None,
    ) -> None:
        self.nlp, self.path, self.settings = nlp, path, settings
        self.program_feed = program_feed  # the program's F(s): sd stays below it (and below feed_max)
        self.start_law = start_law  # the program's feed law: cold guesses follow it from where s is
        self.deadline = deadline  # finish = "duration": the path done and at rest by then, no later
        self.end_pose = end_pose  # cyclic: the pose the task ends in, at rest
        self.max_steps = int(np.ceil(settings.max_duration / settings.h - 1e-9))
        self.i_s = 2 * nlp.n  # index of s in the state; sd follows it
        self.rest_from: float | None = None  # [s] the end and rest are required from this time on
        self.done_from: float | None = None  # [s] the path is done (s = L) from this time on
        self.loss = 0.0  # [J] drive losses of the applied intervals
        self.hold_loss = 0.0  # [J] what holding their poses at rest would have lost
        self.feed_square = 0.0  # [m^2/s] the integral of sd^2 over them
        self.travelled = 0.0  # [m] s reached
        self.slow_since: float | None = None  # [s] since when the feed has been below STALL_FEED
        if deadline is not None:  # the end time is the scenario's, fixed from the start (no feed reward)
            self.rest_from = deadline
        self.feed_bound = (  # sd below the program's F (and where D keeps up with the law, at its feed)
            ProgramFeedBound(program_feed, start_law if self._keeps_up_with_the_law else None)
            if program_feed is not None
            else None
        )

    def holding_power(self, q: np.ndarray) -> float:
        """P_w at rest in pose q: the drives' losses under the holding torque -g(q) [W]."""
        robot, drives = self.nlp.robot, self.nlp.drives
        tau = -np.asarray(robot.gravity(q)).ravel()
        return float(drives.power(tau, np.zeros(robot.n))[0])

    def step(self, x: np.ndarray, t0: float, u_prev: np.ndarray, plan: np.ndarray | None):
        nlp, settings, length = self.nlp, self.settings, self.path.length
        s_end = self._plan_s(x, plan)[-1]
        arrives = self.rest_from is not None or self.fixes_end(x, plan)
        remaining = -1.0 if arrives else (length - s_end) / settings.feed_max  # path time left, at least
        if self.deadline is not None:  # the hold time after the horizon, as C's
            remaining = self.deadline - (t0 + nlp.N * settings.h)
        progress = settings.progress_weight
        if progress is None and self.deadline is not None:
            progress = 0.0 if self._keeps_up_with_the_law else self._put_off_cost(x, t0)
        if progress is None:  # what a metre of the rest of the path costs, at least: the holding
            # power at the highest feed, or the loss per metre so far if that is more
            progress = max(
                self.holding_power(x[: nlp.n]) / settings.feed_max,
                self.loss / self.travelled if self.travelled > MIN_TRAVEL else 0.0,
            )
        if arrives and self.rest_from is None:  # from now on: at the end and at rest by this time
            self.rest_from = t0 + nlp.N * settings.h
            if self.end_pose is not None:  # cyclic: the path's end by then, at rest in the start pose after
                # the way back (relaxed later where that is infeasible)
                self.done_from = self.rest_from
                self.rest_from += max(self._way_back(x), settings.h)
        if self.done_from is None and x[self.i_s] >= length - END_TOL:  # the path is done: s = L from
            # now on (from this interval's end on if the state is not exactly there yet)
            exact = x[self.i_s] == length and x[self.i_s + 1] == 0.0
            self.done_from = t0 if exact else t0 + settings.h
        rest_from = np.inf if self.rest_from is None else self.rest_from
        # Once the end time is fixed, the feed reward has bought what it can (finishing sooner) and
        # would only distort the rest: for a fixed distance in a fixed time, the integral of sd^2
        # is largest for stop-and-go (seen: a stop, then a dash at the highest feed to the end).
        p = nlp.parameters(
            x,
            None,
            remaining,
            u_prev,
            progress,
            feed_reward=self.rest_from is None,
            after_end=nlp.after_end(t0, rest_from),
            path_done=self._path_done(t0),
            home=self.end_pose,
            return_time=self._return_time(t0),
        )
        lbx, ubx = nlp.bounds(t0, rest_from, self.end_pose)
        if self.program_feed is not None:
            ubx = self._below_program_feed(ubx, x, plan, t0)
        if self.rest_from is not None or self.done_from is not None:
            lbx, ubx = self._at_the_end(lbx, ubx, t0)
        elif self.slow_since is not None and t0 - self.slow_since >= PUSH_AFTER - 1e-9:
            lbx = self._push(lbx, ubx, x)
        if self.deadline is not None:
            lbx = self._on_time(lbx, ubx, t0)
        return p, lbx, ubx

    @property
    def _keeps_up_with_the_law(self) -> bool:
        """finish = "duration" under the program's feed: :meth:`_on_time` holds D to the feed law's
        s(t), the fastest motion below F, so nothing can be put off and the put-off cost would only
        reward running ahead of the law, which saves nothing with the end time fixed (seen on the
        bracket at 150 %: up to 95 mm ahead, 0.2 % more energy than C; without it 0.7 % less)."""
        return self.deadline is not None and self.start_law is not None and self.program_feed is not None

    def _put_off_cost(self, x: np.ndarray, t0: float) -> float:
        """finish = "duration": what each metre left at the horizon's end costs [J/m].  Finishing
        early saves nothing (the holding time until the deadline is fixed), but a metre put off
        must be made up at a higher feed later: with the motion's losses c sd^2 (c [J s/m^2] the
        losses beyond holding so far over the integral of sd^2 so far), the rest's losses
        c (L - s)^2 / (T - t) grow by 2 c v per metre put off, v the feed the rest needs.  Without
        it the horizon puts progress off against the bound of :meth:`_on_time` and dashes at the end
        (seen on a 0.6 m path in 2.2 s: 0.32 m/s, then 0.4 m/s for the last 0.2 s)."""
        if self.feed_square <= 0.0 or self.travelled <= MIN_TRAVEL:
            return 0.0
        c = max(self.loss - self.hold_loss, 0.0) / self.feed_square
        left = self.deadline - t0
        need = (self.path.length - x[self.i_s]) / left if left > self.settings.h else self.settings.feed_max
        return 2.0 * c * min(need, self.settings.feed_max)

    def _on_time(self, lbx: np.ndarray, ubx: np.ndarray, t0: float) -> np.ndarray:
        """finish = "duration": at every interval's end, the path left must be doable by the deadline
        at ON_TIME_FEED of the highest feed (s >= L - that feed x the time left): the horizon cannot
        put off so much that the end becomes infeasible when it comes into view.  Where the timing
        law D starts from is behind that bound (a cycle time near L / feed_max, whose law needs
        more than 80 % of feed_max), the bound is the law's s(t) instead: the law's motion, which
        C follows, stays a feasible point of D's problem at every step.  Under the program's feed
        (a bound on D's feed, ``program_feed``) the bound is the law's s(t) everywhere: the feed law
        is the fastest motion below the program's F, so a D behind it cannot catch up (seen on the
        bracket: behind it from 18 s on, 57 infeasible steps to the 22.95 s deadline, 9.2 kJ)."""
        nlp, settings, length = self.nlp, self.settings, self.path.length
        lo, lo_u = nlp.unpack(lbx)
        hi, _ = nlp.unpack(ubx)
        ends = nlp.collocation_times(t0)[:, -1]
        left = self.deadline - ends
        wanted = length - ON_TIME_FEED * settings.feed_max * np.maximum(left, 0.0)
        if self._keeps_up_with_the_law:  # (the program's feed law is the fastest motion below its F:
            # behind it, nothing catches up by the deadline; LAW_SLACK behind it, D's bounds and the
            # law's motion are not consistent to the last micrometre between collocation points)
            wanted = self.start_law.s(ends) - LAW_SLACK
        elif self.start_law is not None:
            wanted = np.minimum(wanted, self.start_law.s(ends))
        lo[:, -1, self.i_s] = np.minimum(np.maximum(lo[:, -1, self.i_s], wanted), hi[:, -1, self.i_s])
        return nlp.pack(lo, lo_u)

    def _push(self, lbx: np.ndarray, ubx: np.ndarray, x: np.ndarray) -> np.ndarray:
        """A stall: the next quarter of the horizon must move on along the path at PUSH_FEED at
        least, from its first interval on (a bound on s at each interval's end, capped short of L;
        a bound on sd instead would be met by the later intervals only, and the plan would put
        moving on off from step to step)."""
        nlp, settings = self.nlp, self.settings
        lo, lo_u = nlp.unpack(lbx)
        hi, _ = nlp.unpack(ubx)
        quarter = max(1, nlp.N // 4)
        ends = x[self.i_s] + PUSH_FEED * settings.h * (np.arange(quarter) + 1.0)
        wanted = np.minimum(ends, self.path.length - ARRIVE_TOL)
        lo[:quarter, -1, self.i_s] = np.minimum(
            np.maximum(lo[:quarter, -1, self.i_s], wanted), hi[:quarter, -1, self.i_s]
        )
        return nlp.pack(lo, lo_u)

    def _below_program_feed(self, ubx: np.ndarray, x: np.ndarray, plan: np.ndarray | None, t0: float) -> np.ndarray:
        """sd below the program's F (:mod:`poseopt.mpc.program_feed_bound`), at the points where the
        plan (shifted) puts them."""
        nlp, settings = self.nlp, self.settings
        hi, hi_u = nlp.unpack(ubx)
        s = nlp.unpack(plan)[0][:, :, self.i_s] if plan is not None else np.full((nlp.N, nlp.d), x[self.i_s])
        reach = PROGRAM_LOOKAHEAD * settings.h * settings.feed_max
        cap = self.feed_bound.cap(s, reach, nlp.collocation_times(t0), float(x[self.i_s]), t0)
        hi[:, :, self.i_s + 1] = np.minimum(hi[:, :, self.i_s + 1], cap)
        return nlp.pack(hi, hi_u)

    def _plan_s(self, x: np.ndarray, plan: np.ndarray | None) -> np.ndarray:
        """(N,) s at the ends of the (shifted) plan's intervals; without a plan, where s is now."""
        return self.nlp.unpack(plan)[0][:, -1, self.i_s] if plan is not None else np.full(self.nlp.N, x[self.i_s])

    def _return_time(self, t0: float) -> float | None:
        """``cyclic``: the time the way back to the start pose has after this horizon, until the end
        time (set once the path's end is due, :meth:`step`); None before (while the path goes on,
        the way back would compete with the progress along it: plans that reached the path's end
        were seen to stop short of it)."""
        if self.end_pose is None or self.rest_from is None:
            return None
        return self.rest_from - (t0 + self.nlp.N * self.settings.h)

    def _way_back(self, x: np.ndarray) -> float:
        """[s] the time the joints need to move from state x back to the start pose at their max
        speeds, each from rest to rest (a triangular speed profile: twice the distance over the
        max speed): what the cyclic task allows for the way back after the path's end."""
        n = self.nlp.n
        return float(np.max(2.0 * np.abs(x[:n] - self.end_pose) / self.nlp.robot.max_speed))

    def fixes_end(self, x: np.ndarray, plan: np.ndarray | None) -> bool:
        """Whether :meth:`step` fixes the end time at this step (False once it is fixed): the plan
        at the path's end (and so its TCP at rest) for the last quarter of its horizon, so that rest
        can be required from the horizon's end on without asking for a sudden stop; or the robot
        within NEAR_END of it and the plan there by its end; or the path done (with ``cyclic`` the
        path's end is then due, and rest in the start pose :meth:`_way_back` later).  A plan's tail
        is what decides it, so the loop has a real-time iteration's plan converged first."""
        if self.rest_from is not None:  # (fixed already)
            return False
        nlp, length = self.nlp, self.path.length
        s_plan = self._plan_s(x, plan)
        settled = s_plan[-max(1, nlp.N // 4) :] >= length - ARRIVE_TOL
        nearly = x[self.i_s] >= length - NEAR_END and s_plan[-1] >= length - ARRIVE_TOL  # the last millimetre
        return bool(settled.all()) or nearly or x[self.i_s] >= length - END_TOL

    def ends_within(self, t0: float) -> bool:
        """The end -- the path done, at rest -- required within the horizon from t0 (with ``cyclic``
        rest in the start pose; the path's end alone, due before it, is not the task's end then)."""
        end = self.rest_from if self.end_pose is not None else self._end_from
        return end is not None and end <= t0 + self.nlp.N * self.settings.h + 1e-12

    def relax(self, t0: float) -> bool:
        """Where the fixed terminal time makes a step infeasible, move it later by a quarter horizon."""
        settings = self.settings
        if self.deadline is not None:  # finish = "duration": the end time is the task's
            return False
        if self.rest_from is None or self.rest_from > t0 + self.nlp.N * settings.h:
            return False
        if self.rest_from >= settings.max_duration:
            return False
        self.rest_from = min(settings.max_duration, self.rest_from + max(settings.h, 0.25 * self.nlp.N * settings.h))
        return True

    def _at_the_end(self, lbx: np.ndarray, ubx: np.ndarray, t0: float) -> tuple[np.ndarray, np.ndarray]:
        """Bounds from the end time (``rest_from``, where ``bounds`` sets qd = 0 at the interval
        boundaries) or from when the path was done, if earlier: s = L and sd = 0 at the first
        boundary at or after that time, and in the intervals that start there or later sdd = 0,
        so that s = L and sd = 0 follow from the collocation equations, with s <= L, sd >= 0 and
        s_j >= s_{j-1} (``path_done``) let go.  Each of the alternatives failed on the reference
        end: left free, those bounds and s' = sd are all active at once (more active constraints
        than variables: IPOPT took 5-36 s a step); fixed by bounds, s' = sd and sd' = sdd become
        equations in fixed variables only, IPOPT finds "too few degrees of freedom", relaxes the
        fixed bounds and hit the time cap in the steps between the path's end and the end time."""
        nlp, n, length, end_from = self.nlp, self.nlp.n, self.path.length, self._end_from
        (lo, lo_u), (hi, hi_u) = nlp.unpack(lbx), nlp.unpack(ubx)
        after = nlp.starting_from(t0, end_from).astype(bool)
        ends = nlp.collocation_times(t0)[:, -1]
        first = ~after & (ends >= end_from - 1e-12)  # the interval that ends at the first boundary from then on
        lo[first, -1, self.i_s] = hi[first, -1, self.i_s] = length
        lo[first, -1, self.i_s + 1] = hi[first, -1, self.i_s + 1] = 0.0
        lo_u[after, :, n] = hi_u[after, :, n] = 0.0
        lo[after, :, self.i_s], hi[after, :, self.i_s] = 0.0, length + PATH_SLACK
        lo[after, :, self.i_s + 1], hi[after, :, self.i_s + 1] = -self.settings.feed_max, self.settings.feed_max
        return nlp.pack(lo, lo_u), nlp.pack(hi, hi_u)

    @property
    def _end_from(self) -> float:
        """[s] from when s = L: the end time or when the path was done, whichever is earlier (inf: not yet)."""
        return min(t for t in (self.rest_from, self.done_from, np.inf) if t is not None)

    def _path_done(self, t0: float) -> np.ndarray:
        """(N,) 1 for the intervals in which the path is done (see :meth:`_at_the_end`)."""
        return self.nlp.starting_from(t0, self._end_from)

    def cold_guess(self, terms: IKTerms, x: np.ndarray, t0: float) -> np.ndarray:
        """IK along the path from the current s: along the program's feed law where D starts from
        one (``start_law``: its s(t) from the time it is where s is now), else at a constant feed
        (half the highest from rest)."""
        nlp, settings, length = self.nlp, self.settings, self.path.length
        times = nlp.collocation_times(t0)
        if self.start_law is not None:
            s, sd = self._along_start_law(x[self.i_s], times - t0)
        else:
            top = settings.feed_max
            if self.program_feed is not None:
                ahead = np.array([x[self.i_s] + nlp.N * settings.h * top])  # the horizon's stretch at most
                top = min(top, float(self.program_feed.lowest(np.array([x[self.i_s]]), ahead)[0]))
            feed = float(np.clip(x[self.i_s + 1], 0.5 * top, top))
            s = np.minimum(length, x[self.i_s] + feed * (times - t0))
            sd = np.where(s < length, feed, 0.0)
        q, qd = ik_states(nlp, terms, x, self.path.reference(s.ravel()).reshape(nlp.N, nlp.d, -1), t0)
        xs = np.concatenate([q, qd, s[:, :, None], sd[:, :, None]], axis=2)
        tau = holding_torques(nlp, q)
        return nlp.pack(xs, np.concatenate([tau, np.zeros(tau.shape[:2] + (1,))], axis=2))

    def _along_start_law(self, s_now: float, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, sd) of the start law dt after the time at which it is at s_now (its s(t) is monotone:
        that time by bisection)."""
        law, lo, hi = self.start_law, 0.0, self.start_law.duration
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if float(law.s(mid)) < s_now else (lo, mid)
        s, sd, _ = law.evaluate(hi + dt)
        return np.maximum(s, s_now), sd

    def extend(self, terms: IKTerms, plan: np.ndarray, t0: float) -> np.ndarray:
        """The shifted plan with its new last interval moved on along the path at the feed."""
        return extend_last_interval(self.nlp, terms, plan, lambda xs: self.path.reference(xs[:, self.i_s]))

    def applied(self, states: np.ndarray, controls: np.ndarray, t: float) -> str:
        """Keep the loss per metre of path so far (the progress weight), and stop a stalled run
        (not with ``finish = "duration"``: there the robot may wait, and the end is always in reach)."""
        self.loss += interval_energy(self.nlp, states, controls, part=1)
        if self.deadline is not None:
            nlp, weights = self.nlp, self.settings.h * np.asarray(self.nlp.colloc.B)
            self.hold_loss += sum(w * self.holding_power(q) for w, q in zip(weights, states[1:, : nlp.n]))
            self.feed_square += float(weights @ states[1:, self.i_s + 1] ** 2)
        s, sd = states[-1, self.i_s], states[-1, self.i_s + 1]
        self.travelled = s
        if s >= self.path.length - END_TOL or sd > STALL_FEED or self.deadline is not None:
            self.slow_since = None  # (finish = "duration": waiting is allowed, _on_time keeps the end in reach)
        elif self.slow_since is None:
            self.slow_since = t
        elif t - self.slow_since >= self.settings.stall_time:
            return (
                f"the feed stayed below {STALL_FEED:g} m/s for {self.settings.stall_time:g} s at s = {s:.4f} m "
                f"of {self.path.length:.4f} m (t = {t:.2f} s): stalled, the path not done"
            )
        return ""

    def path_done(self, x: np.ndarray, t: float) -> bool:
        return bool(x[self.i_s] >= self.path.length - END_TOL)

    def rest_control(self, x: np.ndarray) -> np.ndarray:
        return np.append(-np.asarray(self.nlp.robot.gravity(x[: self.nlp.n])).ravel(), 0.0)

    def speeds(self, x: np.ndarray) -> np.ndarray:
        """Everything that must be zero at rest: the joint velocities and the feed."""
        return np.append(x[self.nlp.n : 2 * self.nlp.n], x[self.i_s + 1])


__all__ = ["ScaledTiming"]
