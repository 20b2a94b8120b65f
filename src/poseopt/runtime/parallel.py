"""Jobs computed side by side, each in a process of its own (``poseopt compare --jobs``).

Each job runs ``worker(*args, line)`` in a fresh interpreter ("spawn": nothing shared with this
process), at most ``jobs`` at a time, in the order given (the caller puts the longest first);
``line`` is the progress-bar line the job may use.  The worker reports through its exit code and
what it writes to disk; the caller reads that back.

Ctrl-C: every worker runs in a process group of its own, so the terminal's interrupt reaches
only this process; it starts no further job and passes the interrupt on, once, to each running
worker, which stops as ``poseopt run`` stops (keeping and writing what it did), and waits for
them to finish writing.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait

from poseopt.runtime.interrupt import trap

INTERRUPTED = 130  # a worker's exit code when it was interrupted before anything was done


def _in_own_group(worker: Callable[..., None], args: tuple, line: int) -> None:
    """The worker, in a process group of its own (the terminal's Ctrl-C goes to the parent only,
    which passes it on once), with its progress-bar line."""
    if hasattr(os, "setpgrp"):
        os.setpgrp()
    os.environ["POSEOPT_PROGRESS_LINE"] = str(line)
    worker(*args)


def run_side_by_side(
    jobs: Sequence[tuple[str, tuple]], worker: Callable[..., None], at_a_time: int
) -> tuple[dict[str, int], bool]:
    """Run ``worker(*args)`` for each ``(name, args)`` of ``jobs``, ``at_a_time`` processes at a
    time; ``worker`` must be a module-level function (it is started by name in a new interpreter).

    Returns:
        Each job's exit code (130: interrupted before anything was done; a signal's death counts
        as 130 too), and whether Ctrl-C was pressed (jobs not started then are left out).
    """
    ctx = mp.get_context("spawn")
    pending = list(jobs)
    running: dict[str, tuple[mp.process.BaseProcess, int]] = {}
    codes: dict[str, int] = {}
    free_lines = list(range(max(1, at_a_time)))
    with trap() as ctrl_c:
        passed_on = False
        while pending or running:
            while pending and free_lines and not ctrl_c.requested:
                (name, args), line = pending.pop(0), free_lines.pop(0)
                proc = ctx.Process(target=_in_own_group, args=(worker, args, line), name=f"poseopt {name}")
                proc.start()
                running[name] = (proc, line)
            if ctrl_c.requested:
                pending.clear()
                if not passed_on:
                    passed_on = True
                    for proc, _ in running.values():
                        try:
                            os.kill(proc.pid, signal.SIGINT)
                        except ProcessLookupError:  # it has just ended
                            pass
            wait([proc.sentinel for proc, _ in running.values()], timeout=0.5)
            for name, (proc, line) in list(running.items()):
                if not proc.is_alive():
                    proc.join()
                    code = proc.exitcode if proc.exitcode is not None else 1
                    codes[name] = INTERRUPTED if code < 0 else code  # killed by a signal before its handler was up
                    free_lines.append(line)
                    del running[name]
    return codes, ctrl_c.requested


__all__ = ["INTERRUPTED", "run_side_by_side"]
