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
        if how == "computed again":
            print(f"warning: {case.name}: its worker died; the case ran again elsewhere", file=sys.stderr)

    try:
        run_sweep(sweep, cases, out, done, scheduler=scheduler, workers=workers, on_done=said)
    except KeyboardInterrupt:
        target = write_sweep_csv(sweep, cases, done, out)
        print(f"poseopt: interrupted: {len(done)} of {len(cases)} cases done, kept in {target}", file=sys.stderr)
        return 130
    target = write_sweep_csv(sweep, cases, done, out)
    counts = {how: sum(1 for _, h in done.values() if h == how) for how in ("reused", "computed", "computed again")}
    failed = sum(1 for s, _ in done.values() if s.get("status") == "failed")
    print(
        f"sweep {source}: {len(cases)} cases ({counts['computed'] + counts['computed again']} computed, "
        f"{counts['reused']} reused, {failed} failed) -> {target}"
    )
    return 1 if failed else 0


__all__ = ["sweep_command"]
