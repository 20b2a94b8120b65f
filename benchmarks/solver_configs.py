"""Receding-horizon step time of MPPO (C) and sMPPO (D) with different IPOPT configurations.

usage: python benchmarks/solver_configs.py [--steps K] [--method mppo|smppo|both] [config ...]

Runs the first K steps (default 120, i.e. 3 s of the reference task: the start, its ramp and the
first metres of the path) of the reference scenario with the spec's horizon (N_h = 65, n_c = 4),
once per configuration, all in the same process one after the other, and prints the median and
p95 step time, the energy of the applied steps, and both as ratios to the first configuration
(the default).  Wall times on a shared 2-core machine: compare ratios within one run.
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import poseopt
from poseopt.feasibility import start_pose
from poseopt.methods.mppo import IpoptSolver, build_horizon_nlp
from poseopt.methods.receding import FixedTiming, run_receding
from poseopt.methods.smppo import ScaledTiming

CONFIGS: dict[str, dict] = {
    "default": {},  # warm starts: IPOPT's adaptive barrier update from mu 1e-6
    "monotone-mu": {"warm_mu_strategy": "monotone"},  # 0.6x on C's first steps; see docs/performance.md
    "extend-shift": {"shift": "extend"},  # a scenario setting, not an IPOPT option
    "adaptive-mu1e-4": {"warm_mu_init": 1e-4},
    "adaptive-mu1e-8": {"warm_mu_init": 1e-8},
    "monotone-mu1e-4": {"warm_mu_strategy": "monotone", "warm_mu_init": 1e-4},
    "monotone-mu1e-5": {"warm_mu_strategy": "monotone", "warm_mu_init": 1e-5},
    "monotone-mu1e-5+tol1e-4": {"warm_mu_strategy": "monotone", "warm_mu_init": 1e-5, "tol": 1e-4,
                                "constr_viol_tol": 1e-6},
    "bound-push1e-6": {"warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6},
    "tol1e-4": {"tol": 1e-4, "constr_viol_tol": 1e-6},
    "no-mumps-scaling": {"mumps_permuting_scaling": 0, "mumps_scaling": 0},
    "tol1e-4+no-mumps-scaling": {"tol": 1e-4, "constr_viol_tol": 1e-6, "mumps_permuting_scaling": 0,
                                 "mumps_scaling": 0},
    "limited-memory": {"hessian_approximation": "limited-memory"},
}


SETTINGS = ("shift", "warm_mu_strategy", "warm_mu_init")  # keys of a configuration that are MPPO settings, not IPOPT options


def measure(method: str, steps: int, options: dict) -> dict:
    sc = poseopt.load_scenario("paper")
    settings = {k: v for k, v in options.items() if k in SETTINGS}
    options = {k: v for k, v in options.items() if k not in SETTINGS}
    sc = dataclasses.replace(sc, mppo=dataclasses.replace(sc.mppo, **settings),
                             smppo=dataclasses.replace(sc.smppo, **settings))
    robot = sc.robot
    q0 = start_pose(sc, robot)
    if method == "mppo":
        nlp = build_horizon_nlp(robot, sc.drives, sc.mppo)
        task = FixedTiming(nlp, sc.path, sc.timing)
        x0 = np.concatenate([q0, np.zeros(robot.n)])
    else:
        nlp = build_horizon_nlp(robot, sc.drives, sc.smppo, sc.path)
        task = ScaledTiming(nlp, sc.path, sc.smppo)
        x0 = np.concatenate([q0, np.zeros(robot.n), [0.0, 0.0]])
    task.max_steps = steps
    solver = IpoptSolver(nlp, options)
    started = time.perf_counter()
    run = run_receding(nlp, solver, task, x0, label=method)
    total = time.perf_counter() - started
    ms = 1e3 * np.array(run.step_seconds[1:])  # the cold first step aside
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "energy": float(sum(run.applied_energy)),
            "total": total, "status": dict(run.status), "iterations": float(np.median(run.iterations[1:])),
            "s_end": float(run.states[-1][-1][2 * robot.n]) if method == "smppo" else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--method", choices=("mppo", "smppo", "both"), default="both")
    parser.add_argument("configs", nargs="*", default=list(CONFIGS))
    args = parser.parse_args()
    methods = ("mppo", "smppo") if args.method == "both" else (args.method,)
    for method in methods:
        print(f"{method}: first {args.steps} steps of the reference scenario (N_h = 65, n_c = 4)")
        base = None
        for name in args.configs:
            r = measure(method, args.steps, CONFIGS[name])
            base = base or r
            extra = f"  s_end {r['s_end']:.4f} m" if r["s_end"] is not None else ""
            print(f"  {name:<28} median {r['median']:7.1f} ms ({r['median'] / base['median']:.2f}x)  p95 {r['p95']:7.1f} ms"
                  f"  iters {r['iterations']:4.0f}  E {r['energy']:9.3f} J ({r['energy'] / base['energy'] - 1:+.4%})"
                  f"{extra}  {r['status']}", flush=True)


if __name__ == "__main__":
    main()
