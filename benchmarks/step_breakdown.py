"""Where a receding-horizon run's CPU time goes under real-time iterations (the default solver).

usage: python benchmarks/step_breakdown.py [--method mppo|smppo|mppo-3joint] [--scenario S] [--steps K] [KEY=VALUE ...]

Runs the first K steps (default: the whole task) of the scenario S (default: the reference) with the default
settings (KEY=VALUE pairs override MPPO settings, e.g. ``derivatives=interpreted`` or
``infeasible_retry_every=1``, or else are IPOPT options; numbers are read as numbers) and splits the CPU time
(``time.process_time``) of every solve: warm steps whose Newton steps were applied, warm steps
that fell back on IPOPT (the Newton steps before it, and IPOPT's solve), and the other solves
(cold starts, the end phase, infeasible steps), with counts, and the run's energy.  CPU time, so
another job on the machine changes it little; compare runs of one sitting.
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np
from solver_configs import setup  # (the same reference set-up as the solver benchmark's)

from poseopt.mpc.loop import run_receding
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.solvers.rti import RealTimeIteration


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", choices=("mppo", "smppo", "mppo-3joint"), default="mppo")
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--scenario", default="paper", help="a built-in scenario or a TOML file (default: paper)")
    parser.add_argument("settings", nargs="*", help="KEY=VALUE MPPO settings or IPOPT options")
    args = parser.parse_args()
    changes = dict(item.split("=", 1) for item in args.settings)
    changes = {k: _value(v) for k, v in changes.items()}
    nlp, task, x0, options = setup(args.method, changes, args.scenario)
    if nlp.settings.solver != "rti":
        raise SystemExit("this breakdown is of real-time iterations (solver = rti)")
    if args.steps:
        task.max_steps = args.steps
    solver = RealTimeIteration(nlp, IpoptSolver(nlp, options))
    log: list[dict] = []
    newton, ipopt, solve = solver.newton, solver._ipopt, solver.solve
    current: dict = {}

    def timed_newton(*a, **k):
        started = time.process_time()
        out = newton(*a, **k)
        current.update(newton=time.process_time() - started, newton_steps=out[4])
        return out

    def timed_ipopt(*a):
        started = time.process_time()
        out = ipopt(*a)
        current.update(ipopt=time.process_time() - started, ipopt_iterations=out.iterations)
        return out

    def timed_solve(*a):
        current.clear()
        started = time.process_time()
        out = solve(*a)
        log.append(dict(current, total=time.process_time() - started, status=out.detail, step=len(log)))
        return out

    solver.newton, solver._ipopt, solver.solve = timed_newton, timed_ipopt, timed_solve
    started = time.process_time()
    run = run_receding(nlp, solver, task, x0, label=args.method)
    total = time.process_time() - started
    applied = [e for e in log if "newton" in e and "ipopt" not in e]
    fallen = [e for e in log if "newton" in e and "ipopt" in e]
    other = [e for e in log if "newton" not in e]
    print(
        f"{args.method}, {len(run.states)} steps "
        f"({nlp.evaluation} derivatives{', ' + str(changes) if changes else ''}): "
        f"CPU {total:.1f} s in the loop, E {sum(run.applied_energy):.3f} J"
    )
    print(
        f"  Newton steps applied   {len(applied):5d} steps  {sum(e['total'] for e in applied):6.1f} s  "
        f"median {1e3 * np.median([e['total'] for e in applied]) if applied else 0:.1f} ms, Newton steps a step "
        f"{dict(sorted(collections.Counter(e['newton_steps'] for e in applied).items()))}"
    )
    print(
        f"  fell back on IPOPT     {len(fallen):5d} steps  {sum(e['total'] for e in fallen):6.1f} s  "
        f"(Newton steps {sum(e['newton'] for e in fallen):.1f} s, IPOPT {sum(e['ipopt'] for e in fallen):.1f} s, "
        f"median {np.median([e['ipopt_iterations'] for e in fallen]) if fallen else 0:.0f} iterations)"
    )
    if fallen:  # (a few long solves can outweigh the rest: the longest, with their step and iterations)
        longest = sorted(fallen, key=lambda e: -e["ipopt"])[:5]
        print(
            "    IPOPT's longest: "
            + ", ".join(f"{e['ipopt']:.1f} s (step {e['step']}, {e['ipopt_iterations']} it.)" for e in longest)
        )
    print(
        f"  other solves           {len(other):5d}        {sum(e['total'] for e in other):6.1f} s  "
        f"{dict(collections.Counter(e['status'] for e in other))}"
    )
    print(
        f"  not solved: {run.stats.end_phase_followed} steps following the end phase's plan, "
        f"{run.stats.infeasible_waited} waiting after an infeasible step; IPOPT in firm_up etc.: "
        f"{total - sum(e['total'] for e in log):.1f} s with the loop's own work"
    )


if __name__ == "__main__":
    main()
