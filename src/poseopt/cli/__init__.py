"""Command line: ``poseopt run | compare | validate | sweep`` -- a thin layer over
:mod:`poseopt.api` (``compare`` in :mod:`poseopt.cli.compare`, the warnings both print in
:mod:`poseopt.cli.messages`).

Errors a user can cause print one line and exit with code 2, no traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from poseopt import __version__, api
from poseopt.cli.compare import compare_command
from poseopt.cli.messages import interrupted_after, stopped, warn_limits, warn_path
from poseopt.config.loader import load_scenario
from poseopt.errors import PoseoptError
from poseopt.feasibility import check_reachable, check_speed
from poseopt.methods.registry import METHODS
from poseopt.path.describe import describe_path, describe_timing
from poseopt.report.figures import write_figures
from poseopt.report.files import write_result
from poseopt.runtime.interrupt import deferred, is_wrapped_interrupt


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


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    warn_path(scenario, [args.method])
    with deferred() as late:  # Ctrl-C once the method's loop has ended: its result is still written whole
        result = api.run(scenario, args.method, horizon=args.horizon)
        folder = write_result(result, args.out)
    s = result.summary()
    if (code := stopped(args.method, s, folder)) is not None:
        return code
    if late.requested:
        return interrupted_after(args.method, s, folder)
    write_figures([result], folder)
    warn_limits(args.method, s)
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


def _validate(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    robots = [scenario.reduced_robot] + ([scenario.robot] if scenario.additional_joints else [])
    for robot in robots:
        check_speed(scenario, robot)
        check_reachable(scenario, robot)  # the start pose first, then every path point
    warn_path(scenario, list(METHODS))
    joints = " and ".join(f"{r.n}-joint" for r in robots)
    print(f"{scenario.source}: ok: {describe_path(scenario.path)}")
    spec = scenario.timing_spec
    print(f"  timing: {describe_timing(scenario.timing, spec['law'], spec.get('feed_override', 1.0))}")
    if scenario.cell is not None:
        free = "the rotation about it free" if scenario.cell.orientation == "axis" else "the rotation about it held"
        print(
            f"  task: the TCP on the path and the tool axis along it, {free} ({scenario.robot.servo_rows} constraints)"
        )
        meshes, folder = scenario.cell.meshes, scenario.cell.cell.folder
        drawn = f"  drawn: {len(meshes.shapes)} links with their shapes from the URDF"
        if meshes.missing:
            drawn += f"; {len(meshes.missing)} not found below {folder} ({', '.join(meshes.missing)}): stick figure"
        print(drawn)
    print(f"  every path point within reach of the {joints} robot")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from poseopt.sweep.command import sweep_command

    return sweep_command(args.sweep, args.out, scheduler=args.scheduler, workers=args.workers)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"run": _run, "compare": compare_command, "validate": _validate, "sweep": _sweep}[args.command](args)
    except PoseoptError as err:
        print(f"poseopt: error: {err}", file=sys.stderr)
        return err.exit_code
    except (KeyboardInterrupt, RuntimeError) as err:  # (wrapped by CasADi if it landed while a solver was built)
        if isinstance(err, RuntimeError) and not is_wrapped_interrupt(err):
            raise
        print("poseopt: interrupted before anything was finished; nothing more written", file=sys.stderr)
        return 130
    except BrokenPipeError:  # its reader stopped reading (`poseopt validate paper | head -1`): quietly, as `yes` does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # (no second error when Python flushes it)
        return 128 + signal.SIGPIPE


__all__ = ["main"]
