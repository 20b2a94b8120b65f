"""``poseopt compare``: every method on one scenario, each result in a sub-folder of its own
(reused where a finished one of the same scenario and version is there), side by side in
processes of their own on a machine of two or more cores, then the comparison's table, figures
and report."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from poseopt import __version__, api
from poseopt.cli.messages import interrupted_after, stopped, warn_limits, warn_path
from poseopt.config.loader import load_scenario
from poseopt.errors import PoseoptError
from poseopt.methods.registry import METHODS, compared
from poseopt.report.figures import write_figures
from poseopt.report.files import read_result, write_atomic, write_result
from poseopt.report.html import write_html_report
from poseopt.report.tables import comparison_table, paper_applies
from poseopt.runtime.interrupt import deferred, is_wrapped_interrupt
from poseopt.runtime.parallel import INTERRUPTED, run_side_by_side
from poseopt.trajectory import UNFINISHED

# compare --jobs: the order methods are started in, the longest first, so that side by side they end together
LONGEST_FIRST = ("mppo", "smppo", "mppo-3joint", "energy-ik", "ik")


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def default_jobs(todo: list[str]) -> int:
    """compare's default ``--jobs``: one per CPU core, and on a machine of two or more cores at
    least one per receding-horizon run to compute.  Three about equally long runs on two cores end
    together after ~1.5 runs' time side by side, against 2 runs' time two, then one (the same
    results; each step then takes longer in wall time, not in CPU time: the table's "cpu ms")."""
    cores = _cores()
    return cores if cores < 2 else max(cores, sum(METHODS[m].receding for m in todo))


def compare_command(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    methods = compared(scenario)
    if len(methods) < len(METHODS) and (args.methods is None or set(METHODS) - set(methods) & set(args.methods)):
        skipped = ", ".join(m for m in METHODS if m not in methods)
        print(f"{skipped}: not run: {scenario.name} has no additional joints (it would be mppo itself)")
    if args.methods is not None:
        methods = [m for m in methods if m in args.methods]
    warn_path(scenario, methods)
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
    jobs = min(args.jobs or default_jobs(todo), len(todo))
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
    code = stopped(method, s, folder)
    summaries[method if code is None else f"{method} ({s['status']})"] = s
    if code is None:
        warn_limits(method, s)
    results.append(result)
    return code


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
            return results, summaries, interrupted_after(method, result.summary(), folder)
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
                    f"poseopt: error: {method}: its result in {folder} could not be read back (was the scenario or "
                    "poseopt changed while it ran?)",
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
        stopped_code = _tabled(method, result, folder, results, summaries)  # (tabled whatever code is)
        code = code or stopped_code or 0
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


__all__ = ["compare_command", "compute_in_process", "default_jobs"]
