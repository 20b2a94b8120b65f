"""``poseopt sweep``: read and check the sweep file, run its cases, say what happened, write sweep.csv."""

from __future__ import annotations

import sys
from pathlib import Path

from poseopt.runtime.progress import progress
from poseopt.sweep.run import run_sweep, write_sweep_csv
from poseopt.sweep.spec import check_axes, read_sweep


def sweep_command(source: str, out: Path, scheduler: str | None = None, workers: int | None = None) -> int:
    """The command's exit code: 0, 1 where a case failed, 130 when interrupted (what is done kept)."""
    sweep = read_sweep(source)
    out.mkdir(parents=True, exist_ok=True)
    check_axes(sweep, out)
    cases = sweep.cases()
    done: dict = {}
    ticks = iter(progress(range(len(cases)), desc="sweep: cases", unit="case"))

    def said(case, summary, how) -> None:
        next(ticks, None)
        if summary.get("status") == "failed":
            print(f"warning: {case.name}: failed: {summary.get('failure')}", file=sys.stderr)
        elif summary.get("path_end_s", 0.0) is None:
            print(f"warning: {case.name}: the path was not done within the run (see max_duration)", file=sys.stderr)
        if how == "computed again":
            print(f"warning: {case.name}: its worker died; the case ran again elsewhere", file=sys.stderr)

    try:
        run_sweep(sweep, cases, out, done, scheduler=scheduler, workers=workers, on_done=said)
    except KeyboardInterrupt:
        target = write_sweep_csv(sweep, cases, done, out)
        write_front(sweep, out)
        print(f"poseopt: interrupted: {len(done)} of {len(cases)} cases done, kept in {target}", file=sys.stderr)
        return 130
    target = write_sweep_csv(sweep, cases, done, out)
    report = write_front(sweep, out)
    counts = {how: sum(1 for _, h in done.values() if h == how) for how in ("reused", "computed", "computed again")}
    failed = sum(1 for s, _ in done.values() if s.get("status") == "failed")
    print(
        f"sweep {source}: {len(cases)} cases ({counts['computed'] + counts['computed again']} computed, "
        f"{counts['reused']} reused, {failed} failed) -> {target}, {report}"
    )
    return 1 if failed else 0


def write_front(sweep, out: Path) -> Path:
    """The energy-cycle-time figure and report.html of ``out/sweep.csv``; C against D at the same
    cycle time and each series' front printed (every point is in the report)."""
    from poseopt.report.sweep_page import fig_energy_cycle_time, front_rows, pair_rows, write_sweep_report
    from poseopt.sweep.front import read_rows, read_summaries, same_cycle_time, series_of

    rows = read_rows(out / "sweep.csv")
    summaries = read_summaries(rows, out)
    series = series_of(rows, list(sweep.axes), summaries)
    pairs = same_cycle_time(rows, list(sweep.axes), summaries)
    fig_energy_cycle_time(series, out)
    for where, _, c, _, d, change, _ in pair_rows(pairs):
        print(f"  at the same cycle time ({where}): C {c} J, D {d} J ({change})")
    for label, value, time, spent, _, front, cost, _, _ in front_rows(series):
        if not front:
            continue
        words = [f"saves {cost} J per second more" if cost else "", "knee" if "knee" in front else ""]
        words = [w for w in words if w]
        at = f", {value}" if value else ""
        print(f"  front of {label}{at}: {time} s, {spent} J" + (f" ({'; '.join(words)})" if words else ""))
    return write_sweep_report(series, pairs, rows, out, sweep.source, Path(sweep.source).read_text())


__all__ = ["sweep_command"]
