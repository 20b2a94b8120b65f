"""The effort limits of the KR210's joints in the built-in scenario ``kr210`` (its URDF gives none).

usage: python benchmarks/kr210_efforts.py [--scenario kr210]

Runs method A (pseudo-inverse IK) on the scenario and prints, per arm joint, the largest static
gravity torque over A's poses, the largest torque of A's motion, and the limit the rule of
``poseopt.model.cells.effort_rule`` gives: 1.5 x the static torque, or for a joint gravity does
not load (a1, a6) 1.5 x the motion's.  The values go into src/poseopt/scenarios/kr210.toml
([robot.efforts]); a test checks that they still follow from the rule.  A's limits are not
enforced by A (it only follows the path), so the efforts set in the file do not change the result.
"""

from __future__ import annotations

import argparse

import numpy as np

import poseopt
from poseopt.model.cells import effort_rule


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="kr210")
    args = parser.parse_args()
    scenario = poseopt.load_scenario(args.scenario)
    result = poseopt.run(scenario, "ik")
    robot, traj = result.robot, result.trajectory
    static = np.abs(robot.gravity.map(len(traj.q))(traj.q.T).full().T).max(axis=0)
    motion = np.abs(traj.tau).max(axis=0)
    rule = effort_rule(robot, traj.q, traj.tau)
    print(f"{'joint':10s} {'static [N m]':>14s} {'motion [N m]':>14s} {'limit [N m]':>12s}")
    for j, g, m in zip(robot.joints, static, motion):
        if j.name in rule:
            print(f"{j.name:10s} {g:14.1f} {m:14.1f} {rule[j.name]:12.1f}")
    print("\n[robot.efforts]")
    for name, value in rule.items():
        print(f"{name} = {value:.4g}")


if __name__ == "__main__":
    main()
