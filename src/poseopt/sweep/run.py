"""Running a sweep's cases as tasks on Dask: a LocalCluster, or an existing cluster by address.

Each case is one task: it loads its case file, runs its method and writes its usual result
folder (atomically, file by file, as ``poseopt run`` does), and returns its summary row.  A
finished case of the same merged scenario and version is reused without a task.  A case that
fails is a row with status "failed" and the reason; a worker that dies mid-case loses nothing:
the scheduler runs the case again elsewhere (``retries``), and the sweep says so (each attempt
leaves a line in the case's ``attempts.txt``).  Ctrl-C cancels what is running and keeps what is
done.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from poseopt import __version__
from poseopt.sweep.spec import Case, Sweep, write_case_file

UNFINISHED = ("interrupted", "failed")
RETRIES = 2  # a case whose worker dies runs again this many times
LOCAL_WORKER_CONFIG = {  # the LocalCluster's workers: a case is one long single-threaded solve
    # Dask's MALLOC_TRIM_THRESHOLD_ of 64 KiB hands freed memory back to the system at once: a case
    # then spends 3x the system time in page faults (C on the 0.6 m test path: 1.27 s against
    # 0.37 s, its solve 5 % slower); glibc's own threshold instead
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    # the statistical profiler (for the dashboard's profile page) samples every 10 ms
    "distributed.worker.profile.enabled": False,
}


def run_case(case_file: str, method: str, folder: str) -> dict[str, Any]:
    """One case, in a worker: its summary (``status`` "failed" with ``failure`` where it failed)."""
    from poseopt import api
    from poseopt.config.loader import load_scenario
    from poseopt.errors import PoseoptError
    from poseopt.report.files import write_result

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "attempts.txt", "a") as fh:  # (a second line: this case ran again)
        fh.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} pid {os.getpid()}\n")
    try:
        result = api.run(load_scenario(case_file), method)
    except PoseoptError as err:
        return {"status": "failed", "failure": str(err), "method": method}
    write_result(result, out)
    return json.loads((out / "summary.json").read_text())


def finished_summary(case_file: Path, method: str, folder: Path) -> dict[str, Any] | None:
    """The summary of a finished result of the same merged scenario and version in ``folder``."""
    from poseopt.config.loader import load_scenario

    if not (folder / "summary.json").is_file():  # (nothing to reuse: no need to load the case)
        return None
    try:
        summary = json.loads((folder / "summary.json").read_text())
        digest = load_scenario(case_file).digest
    except (OSError, ValueError):
        return None
    except Exception:  # (a case that does not load is run, and fails there with its reason)
        return None
    same = summary.get("scenario_digest") == digest and summary.get("poseopt_version") == __version__
    ok = summary.get("method") == method and summary.get("status") not in (None, *UNFINISHED)
    return summary if same and ok else None


def expected_cost(case_file: Path, method: str) -> float:
    """What orders the cases (Dask runs the highest first): the timing law's duration, a hundredth
    of it for the methods that are not receding-horizon runs (seconds where those take minutes).
    The longest cases start first, so that the last ones to start are short and the workers run
    out of work at nearly the same time."""
    from poseopt.config.loader import load_scenario
    from poseopt.methods.registry import METHODS

    try:
        duration = load_scenario(case_file).timing.duration
    except Exception:  # (a case that does not load fails in its task, with its reason)
        return 0.0
    return float(duration) * (1.0 if METHODS[method].receding else 0.01)


def _client(scheduler: str | None, workers: int | None):
    from distributed import Client, LocalCluster

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        return Client(address), None
    import dask

    n = workers or os.cpu_count() or 1
    with dask.config.set(LOCAL_WORKER_CONFIG):
        cluster = LocalCluster(  # (":0": its HTTP server on a free port, not 8787, which another sweep may hold)
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0"
        )
    return Client(cluster), cluster


def run_sweep(
    sweep: Sweep,
    cases: list[Case],
    out: Path,
    done: dict[str, tuple[dict[str, Any], str]],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    on_done: Callable[[Case, dict[str, Any], str], None] | None = None,
) -> None:
    """Into ``done``: every case's summary and how it came ("reused", "computed", "computed
    again"), by case name, as each finishes.  Interrupted (KeyboardInterrupt), it cancels the rest
    and re-raises, ``done`` holding what is done."""
    from distributed import as_completed

    todo = []
    for case in cases:
        folder = out / "cases" / case.name
        case_file = folder / "case.toml"
        write_case_file(case.data, case_file)
        summary = finished_summary(case_file, case.method, folder)
        if summary is not None:
            done[case.name] = (summary, "reused")
            if on_done:
                on_done(case, summary, "reused")
        else:
            (folder / "attempts.txt").unlink(missing_ok=True)
            todo.append(case)
    if not todo:
        return
    client, cluster = _client(scheduler, workers)
    try:
        futures = {}
        for case in todo:
            folder = out / "cases" / case.name
            key = f"poseopt-{case.name}-{time.time_ns()}"
            future = client.submit(
                run_case,
                str(folder / "case.toml"),
                case.method,
                str(folder),
                key=key,
                retries=RETRIES,
                pure=False,
                priority=expected_cost(folder / "case.toml", case.method),
            )
            futures[future] = case
        try:
            for future in as_completed(futures):
                case = futures[future]
                try:
                    summary = future.result()
                except Exception as err:  # the task itself broke (a worker died RETRIES + 1 times, ...)
                    summary = {"status": "failed", "failure": f"{type(err).__name__}: {err}", "method": case.method}
                attempts = out / "cases" / case.name / "attempts.txt"
                runs = len(attempts.read_text().splitlines()) if attempts.exists() else 1
                how = "computed again" if runs > 1 else "computed"
                done[case.name] = (summary, how)
                if on_done:
                    on_done(case, summary, how)
        except KeyboardInterrupt:
            client.cancel(list(futures))
            raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        for case in todo:  # (interrupted: the cases a worker finished, their results not received here)
            folder = out / "cases" / case.name
            summary = None if case.name in done else finished_summary(folder / "case.toml", case.method, folder)
            if summary is not None:
                done[case.name] = (summary, "computed")


COLUMNS = ("energy_J", "energy_potential_change_J", "duration_s", "status")


def write_sweep_csv(sweep: Sweep, cases: list[Case], done: dict[str, tuple[dict[str, Any], str]], out: Path) -> Path:
    """``sweep.csv``: one row per case (those not done left out), the columns of the contract."""
    target = out / "sweep.csv"
    tmp = out / ".sweep.csv.tmp"
    axes = list(sweep.axes)
    with open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["case", "method", *axes, *COLUMNS, "folder"])
        for case in cases:
            if case.name not in done:
                continue
            summary = done[case.name][0]
            row = [case.name, case.method, *(case.values.get(a, "") for a in axes)]  # ("": not set for it)
            row += [repr(summary[c]) if isinstance(summary.get(c), float) else summary.get(c, "") for c in COLUMNS]
            writer.writerow([*row, str(Path("cases") / case.name)])
    os.replace(tmp, target)
    return target


__all__ = ["run_case", "run_sweep", "write_sweep_csv"]
