"""How method B's energy depends on its gains, beside A and the static holding-loss bound.

usage: python benchmarks/energy_ik_gains.py [--dt 0.002]

For every gain setting (one changed at a time from the defaults) it runs B on the reference
scenario and prints E, its loss and mechanical parts, E - dV and B/A.  The static bound is the
holding loss K_a min g'g over the self-motion at each path point (a 1-D search over the rail
position with the arm's IK), integrated over the timing law: what a method that only holds poses
could reach, ignoring the cost of moving between them.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import poseopt


def static_holding_bound(scenario, margin: float, samples: int = 901, rails: int = 1801) -> float:
    """Loss energy [J] of holding, at every instant, the pose of least K_a g'g on the self-motion.

    Reference robot only (rail + 2-link arm, elbow up): for every rail position on a grid the
    arm's analytic IK gives the pose; poses outside the ranges (less ``margin``) are dropped.
    """
    robot = scenario.reduced_robot
    t = np.linspace(0.0, scenario.timing.duration, samples)
    p = scenario.path.position(scenario.timing.s(t))
    span = robot.upper - robot.lower
    lo, hi = robot.lower + margin * span, robot.upper - margin * span
    rail = np.linspace(lo[0], hi[0], rails)
    dx, dy = p[None, :, 0] - rail[:, None], p[None, :, 1] - 0.8  # from the shoulder
    l1, l2 = 1.2, 1.3
    cos_b = (dx**2 + dy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    beta = -np.arccos(np.clip(cos_b, -1, 1))
    alpha = np.arctan2(dy, dx) - np.arctan2(l2 * np.sin(beta), l1 + l2 * np.cos(beta))
    q = np.stack([np.broadcast_to(rail[:, None], beta.shape), alpha, beta], axis=-1).reshape(-1, 3)
    ok = (np.abs(cos_b).reshape(-1) <= 1) & np.all((q >= lo) & (q <= hi), axis=1)
    g = np.asarray(robot.gravity.map(len(q))(q.T)).T
    holding = (g**2) @ np.array(scenario.drives_for(robot).ka)
    holding = np.where(ok, holding, np.inf).reshape(rails, samples)
    return float(np.trapezoid(holding.min(axis=0), t))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--dt", type=float, default=0.002)
    args = parser.parse_args()
    base = poseopt.load_scenario("paper")
    base = dataclasses.replace(
        base, ik=dataclasses.replace(base.ik, dt=args.dt), energy_ik=dataclasses.replace(base.energy_ik, dt=args.dt)
    )
    a = poseopt.run(base, "ik").evaluation
    print(
        f"dt = {args.dt} s; A: E = {a.energy_J:.1f} J (loss {a.energy_loss_J:.1f}, mech {a.energy_mech_J:.1f}, "
        f"dV {a.energy_potential_change_J:.1f})"
    )
    for margin in (0.0, base.energy_ik.range_margin):
        bound = static_holding_bound(base, margin)
        print(
            f"static holding-loss bound within ranges less {100 * margin:.0f} % margins: {bound:.1f} J "
            f"= {100 * bound / a.energy_loss_J:.1f} % of A's loss, {100 * bound / a.energy_J:.1f} % of A's E"
        )
    defaults = base.energy_ik
    settings = [("defaults", {})]
    settings += [(f"k0={v}", {"k0": v}) for v in (0.0, 0.5, 1.0, 5.0, 20.0)]
    settings += [(f"speed_fraction={v}", {"speed_fraction": v}) for v in (0.25, 1.0)]
    settings += [(f"accel_time={v}", {"accel_time": v}) for v in (0.2, 1.0)]
    settings += [(f"range_margin={v}", {"range_margin": v}) for v in (0.005, 0.05)]
    settings += [(f"alpha={v}", {"alpha": v}) for v in (0.5,)]
    print(
        f"{'B setting':<20} {'E J':>8} {'loss J':>8} {'mech J':>8} {'E-dV J':>8} {'B/A':>7} "
        f"{'(E-dV)/(E-dV)_A':>16} {'time s':>7}  limits"
    )
    for label, change in settings:
        sc = dataclasses.replace(base, energy_ik=dataclasses.replace(defaults, **change))
        started = time.perf_counter()
        r = poseopt.run(sc, "energy-ik")
        ev = r.evaluation
        print(
            f"{label:<20} {ev.energy_J:8.1f} {ev.energy_loss_J:8.1f} {ev.energy_mech_J:8.1f} "
            f"{ev.energy_J - ev.energy_potential_change_J:8.1f} {100 * ev.energy_J / a.energy_J:6.1f}% "
            f"{100 * (ev.energy_J - ev.energy_potential_change_J) / (a.energy_J - a.energy_potential_change_J):15.1f}% "
            f"{time.perf_counter() - started:7.1f}  {sorted(ev.limit_violations)}",
            flush=True,
        )


if __name__ == "__main__":
    main()
