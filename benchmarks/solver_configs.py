"""Receding-horizon step time of MPPO (C) and sMPPO (D) with different solver configurations.

usage: python benchmarks/solver_configs.py [--steps K] [--method mppo|smppo|both] [--scenario S] [config ...]
       python benchmarks/solver_configs.py --overhead [--method ...]

Runs the first K steps (default 120, i.e. 3 s of the reference task: the start, its ramp and the
first metres of the path) of the reference scenario with the spec's horizon (N_h = 65, n_c = 4),
once per configuration, all in the same process one after the other, and prints the median and
p95 step time, the energy of the applied steps, and both as ratios to the first configuration
(`ipopt`, plain IPOPT converged at every step, unless others are named first; `default` is the
settings' defaults: real-time iterations).  Wall times on a shared 2-core machine: compare
ratios within one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import casadi as ca
import numpy as np

import poseopt
from poseopt.config.settings import MPPOSettings, SMPPOSettings
from poseopt.feasibility import start_pose
from poseopt.methods.registry import smppo_task
from poseopt.mpc.fixed_timing import FixedTiming
from poseopt.mpc.loop import run_receding
from poseopt.mpc.scaled_timing import ScaledTiming
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.solvers.ipopt import IpoptSolver
from poseopt.solvers.rti import RealTimeIteration

CONFIGS: dict[str, dict] = {
    "ipopt": {"solver": "ipopt"},  # every warm step converged by IPOPT: shift "insert"; IPOPT's monotone barrier
    # from mu 1e-6 on warm starts; tol 1e-5; perturb_always_cd (the configurations below that set
    # "solver": "ipopt" are variations of it)
    "default": {},  # the settings' defaults: real-time iterations, at most 5 Newton steps, rti_dual_tol 1e-4
    "adaptive-mu": {
        "solver": "ipopt",
        "warm_mu_strategy": "adaptive",
    },  # IPOPT's adaptive barrier update on warm starts
    "plain": {
        "solver": "ipopt",
        "warm_mu_strategy": "adaptive",
        "kkt_regularization": "as-needed",
        "tol": 1e-6,
        "shift": "repeat",
    },  # as before the speed work
    "adaptive-tol1e-6": {"solver": "ipopt", "warm_mu_strategy": "adaptive", "tol": 1e-6},  # with the KKT regularisation
    "tol1e-6": {"solver": "ipopt", "tol": 1e-6},
    "tol1e-4": {"solver": "ipopt", "tol": 1e-4},
    "mu1e-4": {"solver": "ipopt", "warm_mu_init": 1e-4},
    "mu1e-7": {"solver": "ipopt", "warm_mu_init": 1e-7},
    "acceptable": {"solver": "ipopt", "acceptable_tol": 1e-4, "acceptable_iter": 3},
    "adaptive-probing": {"solver": "ipopt", "warm_mu_strategy": "adaptive", "mu_oracle": "probing"},
    "repeat-shift": {
        "solver": "ipopt",
        "shift": "repeat",
    },  # the warm start's new interval a copy of the last
    "insert-shift": {
        "solver": "ipopt",
        "shift": "insert",
    },  # a copy inserted before the horizon's last two intervals (the default)
    "extend-shift": {"solver": "ipopt", "shift": "extend"},  # a scenario setting, not an IPOPT option
    "bound-push1e-6": {"solver": "ipopt", "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6},
    "no-mumps-scaling": {"solver": "ipopt", "mumps_permuting_scaling": 0, "mumps_scaling": 0},
    "limited-memory": {"solver": "ipopt", "hessian_approximation": "limited-memory"},
    "mumps-amd": {
        "solver": "ipopt",
        "mumps_pivot_order": 0,
    },  # MUMPS's fill-reducing ordering (default 7: automatic choice)
    "mumps-amf": {"solver": "ipopt", "mumps_pivot_order": 2},
    "mumps-pord": {"solver": "ipopt", "mumps_pivot_order": 4},
    "mumps-metis": {"solver": "ipopt", "mumps_pivot_order": 5},
    "mumps-qamd": {"solver": "ipopt", "mumps_pivot_order": 6},
    "casadi-derivatives": {
        "solver": "ipopt",
        "own_derivatives": False,
    },  # CasADi derives f's and g's derivatives itself (no CSE)
    "interpreted": {"derivatives": "interpreted"},  # the default, its derivatives interpreted by CasADi, not compiled
    "rti-1": {"solver": "rti", "rti_max_iter": 1, "rti_dual_tol": 0.0},  # real-time iterations: at most 1
    # Newton step a warm step, applied once the constraints are met (the stationarity not checked)
    "rti-2": {"solver": "rti", "rti_max_iter": 2, "rti_dual_tol": 0.0},  # (no stationarity check)
    "rti-3": {"solver": "rti", "rti_max_iter": 3, "rti_dual_tol": 0.0},
    "rti-5": {"solver": "rti", "rti_max_iter": 5, "rti_dual_tol": 0.0},
    "rti-dual1e-4": {
        "solver": "rti",
        "rti_max_iter": 5,
        "rti_dual_tol": 1e-4,
    },  # applied once stationary too (the default)
    "rti-dual1e-5": {"solver": "rti", "rti_max_iter": 5, "rti_dual_tol": 1e-5},
}


# keys of a configuration that are MPPO / sMPPO settings, not IPOPT options (tol and constr_viol_tol
# are both: as settings they reach IPOPT too)
SETTINGS = frozenset(f.name for f in dataclasses.fields(SMPPOSettings))
MPPO_SETTINGS = frozenset(f.name for f in dataclasses.fields(MPPOSettings))


def setup(method: str, options: dict, scenario: str = "paper"):
    """The scenario's (default: the reference's) horizon NLP, task and start state for ``method``
    ("mppo", "mppo-3joint" or "smppo"), with the configuration's MPPO settings; and the IPOPT
    options that are left."""
    sc = poseopt.load_scenario(scenario)
    settings = {k: v for k, v in options.items() if k in SETTINGS}
    options = {k: v for k, v in options.items() if k not in SETTINGS}
    sc = dataclasses.replace(
        sc,
        mppo=dataclasses.replace(sc.mppo, **{k: v for k, v in settings.items() if k in MPPO_SETTINGS}),
        smppo=dataclasses.replace(sc.smppo, **settings),
    )
    robot = sc.reduced_robot if method == "mppo-3joint" else sc.robot
    q0 = start_pose(sc, robot)
    if method in ("mppo", "mppo-3joint"):
        nlp = build_horizon_nlp(robot, sc.drives_for(robot), sc.mppo)
        task = FixedTiming(nlp, sc.path, sc.timing, end_pose=q0 if sc.mppo.cyclic else None)
        x0 = np.concatenate([q0, np.zeros(robot.n)])
    else:  # (as methods/smppo.py builds it: the program's feed, a deadline, ...)
        nlp = build_horizon_nlp(robot, sc.drives_for(robot), sc.smppo, sc.path)
        task = ScaledTiming(nlp, sc.path, sc.smppo, end_pose=q0 if sc.smppo.cyclic else None, **smppo_task(sc))
        x0 = np.concatenate([q0, np.zeros(robot.n), [0.0, 0.0]])
    return nlp, task, x0, options


def recording(solver: IpoptSolver) -> list:
    """Make ``solver`` record every solve: a list, filled as the loop runs, of (the solve's
    arguments (guess, p, lbx, ubx, lam_x, lam_g), its Solution)."""
    solves, plain = [], solver.solve

    def recorded(guess, p, lbx, ubx, lam_x=None, lam_g=None):
        sol = plain(guess, p, lbx, ubx, lam_x, lam_g)
        solves.append(((guess, p, lbx, ubx, lam_x, lam_g), sol))
        return sol

    solver.solve = recorded
    return solves


def measure(method: str, steps: int, options: dict, scenario: str = "paper") -> dict:
    own = options.get("own_derivatives", True)
    nlp, task, x0, options = setup(method, {k: v for k, v in options.items() if k != "own_derivatives"}, scenario)
    robot = nlp.robot
    task.max_steps = steps
    solver = IpoptSolver(nlp, options, own_derivatives=own)
    if nlp.settings.solver == "rti":  # Newton steps on warm steps, this IPOPT for the rest
        solver = RealTimeIteration(nlp, solver)
    solves = recording(solver)
    started = time.perf_counter()
    run = run_receding(nlp, solver, task, x0, label=method)
    total = time.perf_counter() - started
    ms = 1e3 * np.array(run.stats.step_seconds[1:])  # the cold first step aside
    seconds, iters, functions = (
        np.array(v, float)
        for v in zip(  # the cold first solve aside
            *((sol.seconds, sol.iterations, sum(sol.stats.values())) for _, sol in solves[1:])
        )
    )
    return {
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "energy": float(sum(run.applied_energy)),
        "total": total,
        "status": dict(run.stats.status),
        "iterations": float(np.median(run.stats.iterations[1:])),
        # per IPOPT iteration: all of it, and the part spent evaluating f, g and their derivatives
        "ms_per_iteration": 1e3 * float(np.median(seconds / np.maximum(iters, 1))),
        "function_share": float(np.median(functions / seconds)),
        "rti": isinstance(solver, RealTimeIteration),
        "fallbacks": getattr(solver, "fallbacks", 0),
        "s_end": float(run.states[-1][-1][2 * robot.n]) if method == "smppo" else None,
        # where the run is along the rail / hex_x direction (holding still costs nothing along it:
        # how far a configuration drifts from IPOPT's run, docs/performance.md)
        "hex_x_end": float(run.states[-1][-1][robot.names.index("hex_x")]) if "hex_x" in robot.names else None,
    }


def overhead(method: str, steps: int, sample: int = 10) -> None:
    """Where a warm step's time goes: the first ``steps`` steps with the default configuration,
    then ``sample`` of their warm NLPs solved again with IPOPT stopped after 1 and after 2
    iterations (the difference is one iteration; what 1 iteration costs beyond it is the fixed
    cost of a solve: IPOPT's set-up and MUMPS' symbolic analysis), and the NLP's functions
    (f, grad f, g, its Jacobian, the Lagrangian's Hessian) evaluated on their own."""
    nlp, task, x0, options = setup(method, {})
    task.max_steps = steps
    solver = IpoptSolver(nlp)
    solves = recording(solver)
    run = run_receding(nlp, solver, task, x0, label=method)
    warm = [args for args, _ in solves if args[4] is not None]
    picks = [warm[i] for i in np.linspace(0, len(warm) - 1, min(sample, len(warm))).astype(int)]
    times = {}
    for limit in (1, 2):
        # the barrier update given explicitly: a capped (so unconverged) monotone solve is then not
        # redone with the adaptive one (IpoptSolver.solve), which would time two solves
        capped = IpoptSolver(nlp, {"max_iter": limit, "mu_strategy": nlp.settings.warm_mu_strategy})
        times[limit] = np.median([min(capped.solve(*args).seconds for _ in range(3)) for args in picks])
    per_iteration = times[2] - times[1]
    x, p = nlp.x, nlp.p
    fns = nlp.derivatives  # what IPOPT is given (common subexpressions eliminated)
    parts = {
        "f": (ca.Function("f", [x, p], [nlp.f]), 2),
        "g": (ca.Function("g", [x, p], [nlp.g]), 2),
        "f, grad f": (fns["grad_f"], 2),
        "g, jac g": (fns["jac_g"], 2),
        "hess L": (fns["hess_lag"], 4),
    }
    evaluation = {}
    for name, (fun, n_in) in parts.items():
        inputs = (lambda a: (a[0], a[1])) if n_in == 2 else (lambda a: (a[0], a[1], 1.0, a[5]))
        evaluation[name] = np.median([_timed(fun, *inputs(args)) for args in picks])
    print(
        f"{method}: {len(picks)} warm steps of the first {steps}; "
        f"median {np.median(run.stats.iterations[1:]):.0f} iterations a step"
    )
    print(
        f"  one IPOPT iteration {1e3 * per_iteration:.1f} ms; "
        f"fixed cost of a solve {1e3 * (times[1] - per_iteration):.1f} ms"
    )
    print("  evaluation on its own: " + ", ".join(f"{k} {1e3 * v:.2f} ms" for k, v in evaluation.items()))
    inside = evaluation["hess L"] + evaluation["g, jac g"] + evaluation["f, grad f"]
    print(
        f"  so per iteration: functions >= {1e3 * inside:.1f} ms, linear algebra and IPOPT <= "
        f"{1e3 * (per_iteration - inside):.1f} ms (KKT system of {nlp.x.numel() + nlp.g.numel()} rows)"
    )


def _timed(fun, *args, repeat: int = 5) -> float:
    best = np.inf
    for _ in range(repeat):
        started = time.perf_counter()
        fun(*args)
        best = min(best, time.perf_counter() - started)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--method", choices=("mppo", "smppo", "both"), default="both")
    parser.add_argument("--overhead", action="store_true", help="split a warm step into fixed and per-iteration cost")
    parser.add_argument("--scenario", default="paper", help="a built-in scenario or a TOML file (default: paper)")
    parser.add_argument("configs", nargs="*", default=list(CONFIGS))
    args = parser.parse_args()
    methods = ("mppo", "smppo") if args.method == "both" else (args.method,)
    if args.overhead:
        for method in methods:
            overhead(method, args.steps)
        return
    for method in methods:
        print(f"{method}: first {args.steps} steps of the scenario {args.scenario}")
        base = None
        for name in args.configs:
            r = measure(method, args.steps, CONFIGS[name], args.scenario)
            base = base or r
            extra = f"  IPOPT fallbacks {r['fallbacks']}" if r["rti"] else ""
            extra += f"  s_end {r['s_end']:.4f} m" if r["s_end"] is not None else ""
            extra += f"  hex_x_end {r['hex_x_end']:+.5f} m" if r["hex_x_end"] is not None else ""
            share = f"{r['function_share']:.0%}" if r["function_share"] else "-"  # (IPOPT's timing statistics only)
            print(
                f"  {name:<28} median {r['median']:7.1f} ms ({r['median'] / base['median']:.2f}x)  "
                f"p95 {r['p95']:7.1f} ms"
                f"  iters {r['iterations']:4.0f} ({r['ms_per_iteration']:.1f} ms each, {share} in"
                f" the NLP's functions)  E {r['energy']:9.3f} J ({r['energy'] / base['energy'] - 1:+.4%})"
                f"{extra}  {r['status']}",
                flush=True,
            )


if __name__ == "__main__":
    main()
