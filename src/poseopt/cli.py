"""Command line: ``poseopt run | compare | validate`` -- a thin layer over :mod:`poseopt.api`.

Errors a user can cause print one line and exit with code 2, no traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from poseopt import __version__, api
from poseopt.config.loader import load_scenario
from poseopt.errors import PoseoptError, SolverError
from poseopt.feasibility import check_reachable, check_speed, tcp_acceleration_warning
from poseopt.methods.registry import METHODS, compared
from poseopt.path.describe import describe_path, describe_timing
from poseopt.report.figures import write_figures
from poseopt.report.files import read_result, write_atomic, write_result
from poseopt.report.html import write_html_report
from poseopt.report.tables import comparison_table, paper_applies
from poseopt.runtime.interrupt import deferred, is_wrapped_interrupt
from poseopt.runtime.parallel import INTERRUPTED, run_side_by_side
from poseopt.solvers.registry import OK_DETAILS
from poseopt.trajectory import UNFINISHED


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="poseopt", description="Energy-optimal joint trajectories for redundant machining robots."
    )
    parser.add_argument("--version", action="version", version=f"poseopt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    scen = "a built-in scenario name (paper) or the path of a scenario TOML file"
    p = sub.add_parser("run", help="run one method and write its result files")
    p.add_argument("scenario", help=scen)
    p.add_argument(
        "--method",
        required=True,
        choices=list(METHODS),
        help="the method to run (mppo-3joint: MPPO on the robot without its additional joints; "
        "smppo: MPPO with the timing law optimised)",
    )
    p.add_argument("--out", required=True, type=Path, help="output folder (trajectory.csv, summary.json)")
    p.add_argument(
        "--horizon",
        choices=("receding", "full"),
        default="receding",
        help="MPPO: receding horizon (default) or the whole task as one NLP, started from it",
    )
    p = sub.add_parser("compare", help="run every method, write one sub-folder each and print a table")
    p.add_argument("scenario", nargs="?", default="paper", help=scen + " (default: paper)")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument(
        "--fresh",
        action="store_true",
        help="recompute every method (default: reuse a finished result of the same scenario and version)",
    )
    p.add_argument(
        "--jobs",
        type=_jobs,
        default=None,
        help="how many methods to compute at the same time, each in a process of its own "
        "(default: one per CPU core, and at least one per receding-horizon method on 2+ cores; "
        "1: one after the other in this process)",
    )
    p.add_argument(
        "--methods",
        type=_methods,
        default=None,
        help=f"the methods to compare, comma-separated (default: all of {', '.join(METHODS)})",
    )
    p = sub.add_parser("validate", help="check a scenario file and the reachability of its path")
    p.add_argument("scenario", help=scen)
    p = sub.add_parser("sweep", help="run every case of a sweep file as tasks on Dask, write sweep.csv")
    p.add_argument("sweep", help="a sweep TOML file (docs/sweeps.md)")
    p.add_argument("--out", required=True, type=Path, help="output folder (sweep.csv, cases/)")
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of a running Dask scheduler, e.g. tcp://host:8786 (default: DASK_SCHEDULER_ADDRESS, "
        "else a local cluster of one process per core)",
    )
    p.add_argument(
        "--workers", type=_jobs, default=None, help="worker processes of the local cluster (default: one per core)"
    )
    return parser


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


def _methods(text: str) -> list[str]:
    names = [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in names if m not in METHODS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"must be methods from {', '.join(METHODS)}, comma-separated, got {text!r}")
    return [m for m in METHODS if m in names]  # (in the table's order)


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _default_jobs(todo: list[str]) -> int:
    """compare's default ``--jobs``: one per CPU core, and on a machine of two or more cores at
    least one per receding-horizon run to compute.  Three about equally long runs on two cores end
    together after ~1.5 runs' time side by side, against 2 runs' time two, then one (the same
    results; each step then takes longer in wall time, not in CPU time: the table's "cpu ms")."""
    cores = _cores()
    return cores if cores < 2 else max(cores, sum(METHODS[m].receding for m in todo))


OK_STATUS = ("converged", *OK_DETAILS)  # (an IK sample's word, and the horizon solvers')
# compare --jobs: the order methods are started in, the longest first, so that side by side they end together
LONGEST_FIRST = ("mppo", "smppo", "mppo-3joint", "energy-ik", "ik")


def _warn_limits(method: str, summary: dict) -> None:
    """One warning line for everything in a result that is not what was asked for."""
    warn = lambda text: print(f"warning: {method}: {text}", file=sys.stderr)  # noqa: E731
    for kind, joints in summary["limit_violations"].items():
        worst = ", ".join(f"{j} by {v:.3g}" for j, v in joints.items())
        warn(f"the trajectory exceeds the {kind} limits: {worst}")
    failed = {k: v for k, v in summary.get("solver_status", {}).items() if k not in OK_STATUS}
    if failed:
        warn(f"not every step converged: {failed}")
    if summary.get("fallback_steps"):
        warn(
            f"{len(summary['fallback_steps'])} steps applied a fallback "
            f"(first at step {summary['fallback_steps'][0]}); "
            f"{len(summary.get('unconverged_steps', []))} of them an unconverged solution"
        )
    if summary.get("at_rest") is False:
        warn(
            f"not at rest {summary['settle_time_s']:g} s after the path's end; "
            f"TCP speed left {summary['tcp_speed_end_m_s']:.3g} m/s"
        )
    if summary.get("stopped"):
        warn(f"stopped early: {summary['stopped']}")
    elif summary.get("path_end_s", 0.0) is None:
        warn("the path was not done within the run (see max_duration)")
    if summary["max_error_m"] > 1e-6:
        warn(f"the TCP leaves the path by up to {summary['max_error_m']:.3g} m at the samples")
    if str(summary.get("derivatives", "")).startswith("interpreted ("):  # asked for compiled, not possible
        warn(f"derivatives {summary['derivatives']}: the same results, each step slower")


def _stopped(method: str, summary: dict, folder: Path) -> int | None:
    """For a run that did not finish (Ctrl-C, or the solver stopped it): one line and the exit code."""
    done = f'wrote what was done ({summary["duration_s"]:g} s of the task, status "{summary["status"]}") to {folder}'
    if summary["status"] == "interrupted":
        print(f"poseopt: interrupted: {method}: {done}", file=sys.stderr)
        return 130
    if summary["status"] == "failed":
        print(f"poseopt: error: {method}: {summary['failure']}; {done}", file=sys.stderr)
        return SolverError.exit_code
    return None


def _interrupted_after(method: str, summary: dict, folder: Path) -> int:
    """Ctrl-C after the method's run had ended (while its result was assembled and written): one
    line, exit code 130; the result is whole, its figures not drawn."""
    print(
        f'poseopt: interrupted: {method}: the run was done; wrote it whole (status "{summary["status"]}") '
        f"to {folder}, no figures",
        file=sys.stderr,
    )
    return 130


def _warn_path(scenario, methods) -> None:
    """The task's own limits, said once before solving (see feasibility.tcp_acceleration_warning),
    and what reading the path left out (M/S/T words, moves along Z)."""
    layout = scenario.path.layout
    for note in layout.notes if layout is not None else ():
        print(f"warning: {scenario.path.source}: {note}", file=sys.stderr)
    if any(METHODS[m].robot == "full" and METHODS[m].timing == "reference" for m in methods):
        text = tcp_acceleration_warning(scenario, scenario.robot)
        if text:
            print(f"warning: {text}", file=sys.stderr)


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    _warn_path(scenario, [args.method])
    with deferred() as late:  # Ctrl-C once the method's loop has ended: its result is still written whole
        result = api.run(scenario, args.method, horizon=args.horizon)
        folder = write_result(result, args.out)
    s = result.summary()
    if (code := _stopped(args.method, s, folder)) is not None:
        return code
    if late.requested:
        return _interrupted_after(args.method, s, folder)
    write_figures([result], folder)
    _warn_limits(args.method, s)
    print(
        f"{args.method}: energy spent (E - dV) {s['energy_J'] - s['energy_potential_change_J']:.1f} J, "
        f"E {s['energy_J']:.1f} J (loss {s['energy_loss_J']:.1f} J, mech {s['energy_mech_J']:.1f} J), "
        f"RMSE {s['rmse_m']:.2e} m, max dense error {s['max_error_dense_m']:.2e} m, "
        f"solved in {s['solve_time_s']:.2f} s -> {folder}"
    )
    if "offline_starts" in s:
        _print_offline(args.method, s)
    return 0


def _print_offline(method: str, s: dict) -> None:
    """``--horizon full``: each start of the whole-task NLP, the best, and the receding horizon's gap."""
    for start in s["offline_starts"]:
        print(
            f"{method}: whole task as one NLP from the {start['start']} start: {start['status']} in "
            f"{start['iterations']} iterations, E - dV {start['energy_spent_J']:.1f} J, E {start['energy_J']:.1f} J"
        )

    def gap(label: str, mpc: str, full: str, minus: str, over: str) -> str:
        ratio = f"{s[over]:.3f}" if s.get(over) is not None else "- (best <= 0)"
        return f"{label} {s[mpc]:.1f} against {s[full]:.1f} J (+{s[minus]:.1f} J, ratio {ratio})"

    best = s["offline_best_start"] or "none converged"
    spent = gap(
        "E - dV",
        "energy_spent_mpc_J",
        "energy_spent_full_J",
        "spent_mpc_minus_spent_full_J",
        "spent_mpc_over_spent_full",
    )
    energy = gap("E", "energy_mpc_J", "energy_full_J", "E_mpc_minus_E_full_J", "E_mpc_over_E_full")
    print(f"{method}: receding horizon against the best whole-task solution ({best}): {spent}; {energy}")


def _compare(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    methods = compared(scenario)
    if len(methods) < len(METHODS) and (args.methods is None or set(METHODS) - set(methods) & set(args.methods)):
        skipped = ", ".join(m for m in METHODS if m not in methods)
        print(f"{skipped}: not run: {scenario.name} has no additional joints (it would be mppo itself)")
    if args.methods is not None:
        methods = [m for m in methods if m in args.methods]
    _warn_path(scenario, methods)
    reused = {}
    for method in methods:
        folder = args.out / method
        result = None if args.fresh else read_result(folder, scenario, method)
        if result is not None:
            print(
                f"{method}: reusing the finished result in {folder} (scenario {scenario.digest}, "
                f"poseopt {__version__}; --fresh recomputes it)"
            )
            reused[method] = result
    todo = [m for m in methods if m not in reused]
    jobs = min(args.jobs or _default_jobs(todo), len(todo))
    if jobs > 1:
        results, summaries, code = _compare_side_by_side(args, scenario, reused, todo, jobs, methods)
    else:
        results, summaries, code = _compare_in_turn(args, scenario, reused, methods)
    if not summaries:
        return code
    write_figures(results, args.out)
    table = comparison_table(summaries, paper=paper_applies(scenario))
    write_atomic(args.out / "comparison.txt", table + "\n")
    report = write_html_report(results, summaries, args.out)
    print(f"scenario {scenario.name}: {scenario.description}")
    print(table)
    print(f"results in {args.out}, report {report}")
    return code


def _tabled(method: str, result, folder: Path, results: list, summaries: dict) -> int | None:
    """Add ``result`` to the comparison (as "method (status)" if it did not finish, else with its
    warnings); the exit code of a run that did not finish (said in one line), else None."""
    s = result.summary()
    stopped = _stopped(method, s, folder)
    summaries[method if stopped is None else f"{method} ({s['status']})"] = s
    if stopped is None:
        _warn_limits(method, s)
    results.append(result)
    return stopped


def _compare_in_turn(args: argparse.Namespace, scenario, reused: dict, methods: list[str]) -> tuple[list, dict, int]:
    """The methods one after the other in this process; stops at the first one that did not finish
    (keeping the table and report of the finished ones, and that one's part)."""
    summaries, results = {}, []
    for method in methods:
        folder = args.out / method
        result = reused.get(method)
        late = None
        if result is None:
            with deferred() as late:  # (as in run: a finished method is written whole)
                result = api.run(scenario, method)
                write_result(result, folder)
        if result.summary()["status"] not in UNFINISHED and not (late and late.requested):
            write_figures([result], folder, missing_only=method in reused)  # (a reused result's are there)
        if (code := _tabled(method, result, folder, results, summaries)) is not None:
            return results, summaries, code
        if late and late.requested:  # Ctrl-C after its run: tabled, nothing more computed
            return results, summaries, _interrupted_after(method, result.summary(), folder)
    return results, summaries, 0


def _compare_side_by_side(
    args: argparse.Namespace, scenario, reused: dict, todo: list[str], jobs: int, methods: list[str]
) -> tuple[list, dict, int]:
    """The methods to compute in ``jobs`` processes (poseopt.parallel), then every result read back
    from its folder; Ctrl-C keeps what each running method had done (see poseopt.parallel)."""
    order = sorted(todo, key=lambda m: LONGEST_FIRST.index(m) if m in LONGEST_FIRST else -1)
    print(f"computing {', '.join(order)}: {jobs} at a time, each in a process of its own", flush=True)
    work = [(m, (str(args.scenario), m, str(args.out / m))) for m in order]
    codes, interrupted = run_side_by_side(work, compute_in_process, jobs)
    summaries, results = {}, []
    code = 130 if interrupted else 0
    for method in methods:
        folder = args.out / method
        if method in reused:
            result = reused[method]
            write_figures([result], folder, missing_only=True)  # (drawn when it was computed)
        elif codes.get(method) == 0:  # its figures were written by its worker
            result = read_result(folder, scenario, method, finished_only=False)
            if result is None:
                print(
                    f"poseopt: error: {method}: its result in {folder} could not be read back (was the scenario "
                    "changed while it ran?)",
                    file=sys.stderr,
                )
                code = code or 1
                continue
        else:
            if method in codes:
                if codes[method] == 130:
                    print(f"poseopt: interrupted: {method}: before anything was done; nothing written", file=sys.stderr)
                code = code or codes[method]
            continue
        stopped = _tabled(method, result, folder, results, summaries)
        code = code or stopped or 0
    return results, summaries, code


def compute_in_process(source: str, method: str, folder: str) -> None:
    """One method of ``compare --jobs``, in a process of its own, as ``poseopt run SOURCE --method
    METHOD --out FOLDER`` runs it (its result files, and its figures if it finished); exits with
    the CLI's code (130: interrupted before anything was done)."""
    try:
        with deferred() as late:  # Ctrl-C once the loop has ended: the result is still written whole
            result = api.run(load_scenario(source), method)
            write_result(result, Path(folder))
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # (and its figures, unless Ctrl-C came before them)
        if result.summary()["status"] not in UNFINISHED and not late.requested:
            write_figures([result], Path(folder))
    except PoseoptError as err:
        print(f"poseopt: error: {method}: {err}", file=sys.stderr)
        sys.exit(err.exit_code)
    except (KeyboardInterrupt, RuntimeError) as err:  # (wrapped by CasADi if it landed while a solver was built)
        if isinstance(err, RuntimeError) and not is_wrapped_interrupt(err):
            raise
        sys.exit(INTERRUPTED)
    sys.exit(0)


def _validate(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    robots = [scenario.reduced_robot] + ([scenario.robot] if scenario.additional_joints else [])
    for robot in robots:
        check_speed(scenario, robot)
        check_reachable(scenario, robot)  # the start pose first, then every path point
    _warn_path(scenario, list(METHODS))
    joints = " and ".join(f"{r.n}-joint" for r in robots)
    print(f"{scenario.source}: ok: {describe_path(scenario.path)}")
    spec = scenario.timing_spec
    print(f"  timing: {describe_timing(scenario.timing, spec['law'], spec.get('feed_override', 1.0))}")
    if scenario.cell is not None:
        free = "the rotation about it free" if scenario.cell.orientation == "axis" else "the rotation about it held"
        print(
            f"  task: the TCP on the path and the tool axis along it, {free} ({scenario.robot.servo_rows} constraints)"
        )
    print(f"  every path point within reach of the {joints} robot")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from poseopt.sweep.command import sweep_command

    return sweep_command(args.sweep, args.out, scheduler=args.scheduler, workers=args.workers)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"run": _run, "compare": _compare, "validate": _validate, "sweep": _sweep}[args.command](args)
    except PoseoptError as err:
        print(f"poseopt: error: {err}", file=sys.stderr)
        return err.exit_code
    except (KeyboardInterrupt, RuntimeError) as err:  # (wrapped by CasADi if it landed while a solver was built)
        if isinstance(err, RuntimeError) and not is_wrapped_interrupt(err):
            raise
        print("poseopt: interrupted before anything was finished; nothing more written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
