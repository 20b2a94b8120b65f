"""What ``run`` and ``compare`` say about a result: one warning line for each thing in it that
is not what was asked for, the line and exit code of a run that did not finish, and the task's
own limits said before solving."""

from __future__ import annotations

import sys
from pathlib import Path

from poseopt.errors import SolverError
from poseopt.feasibility import tcp_acceleration_warning
from poseopt.methods.registry import METHODS
from poseopt.solvers.registry import OK_DETAILS

OK_STATUS = ("converged", *OK_DETAILS)  # (an IK sample's word, and the horizon solvers')


def warn_limits(method: str, summary: dict) -> None:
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
    if str(summary.get("kkt_order", "")).startswith("amd ("):  # C's nested-dissection order not possible
        warn(f"KKT factorisation in {summary['kkt_order']} order: each step slower")


def stopped(method: str, summary: dict, folder: Path) -> int | None:
    """For a run that did not finish (Ctrl-C, or the solver stopped it): one line and the exit code."""
    done = f'wrote what was done ({summary["duration_s"]:g} s of the task, status "{summary["status"]}") to {folder}'
    if summary["status"] == "interrupted":
        print(f"poseopt: interrupted: {method}: {done}", file=sys.stderr)
        return 130
    if summary["status"] == "failed":
        print(f"poseopt: error: {method}: {summary['failure']}; {done}", file=sys.stderr)
        return SolverError.exit_code
    return None


def interrupted_after(method: str, summary: dict, folder: Path) -> int:
    """Ctrl-C after the method's run had ended (while its result was assembled and written): one
    line, exit code 130; the result is whole, its figures not drawn."""
    print(
        f'poseopt: interrupted: {method}: the run was done; wrote it whole (status "{summary["status"]}") '
        f"to {folder}, no figures",
        file=sys.stderr,
    )
    return 130


def warn_path(scenario, methods) -> None:
    """The task's own limits, said once before solving (see feasibility.tcp_acceleration_warning),
    and what reading the path left out (M/S/T words, moves along Z)."""
    layout = scenario.path.layout
    for note in layout.notes if layout is not None else ():
        print(f"warning: {scenario.path.source}: {note}", file=sys.stderr)
    if any(METHODS[m].robot == "full" and METHODS[m].timing == "reference" for m in methods):
        text = tcp_acceleration_warning(scenario, scenario.robot)
        if text:
            print(f"warning: {text}", file=sys.stderr)


__all__ = ["OK_STATUS", "interrupted_after", "stopped", "warn_limits", "warn_path"]
