"""Methods computed side by side, each in a process of its own (``poseopt compare --jobs``).

Each method runs as ``poseopt run`` would run it -- load the scenario, solve, write its folder
(the result files, and its figures when it finished) -- in a fresh interpreter ("spawn": nothing
shared with this process), at most ``jobs`` at a time, in the order given (the caller puts the
longest first).  The caller reads the folders back (:func:`poseopt.report.files.read_result`), so
what ``compare`` reports is what is on disk.

Ctrl-C: every worker runs in a process group of its own, so the terminal's interrupt reaches
only this process; it starts no further method and passes the interrupt on, once, to each
running worker, which stops as ``poseopt run`` stops (a receding-horizon loop or an IK sweep
keeps what it applied and writes it; a method interrupted before anything was done writes
nothing), and waits for them to finish writing.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
from multiprocessing.connection import wait
from pathlib import Path

INTERRUPTED = 130  # a worker's exit code when it was interrupted before anything was done


def _worker(source: str, method: str, folder: str, line: int) -> None:
    """One method, as ``poseopt run SOURCE --method METHOD --out FOLDER``; exits with the CLI's code."""
    if hasattr(os, "setpgrp"):  # the terminal's Ctrl-C goes to the parent only, which passes it on once
        os.setpgrp()
    os.environ["POSEOPT_PROGRESS_LINE"] = str(line)  # one progress-bar line per running worker
    from poseopt import api
    from poseopt.errors import PoseoptError
    from poseopt.interrupt import deferred, is_wrapped_interrupt
    from poseopt.report.figures import write_figures
    from poseopt.report.files import write_result
    from poseopt.scenario import load_scenario
    from poseopt.trajectory import UNFINISHED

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


def run_side_by_side(source: str, methods: list[str], out: Path, jobs: int) -> tuple[dict[str, int], bool]:
    """Compute ``methods`` on the scenario ``source`` (a built-in name or a file), each into
    ``out / method``, ``jobs`` at a time.  Returns each method's exit code (0: its folder holds a
    result; 130: interrupted before anything was done; another: the error it printed) and whether
    Ctrl-C was pressed (methods not started then are left out of the codes)."""
    from poseopt.interrupt import trap

    ctx = mp.get_context("spawn")
    pending = list(methods)
    running: dict[str, tuple[mp.process.BaseProcess, int]] = {}
    codes: dict[str, int] = {}
    free_lines = list(range(max(1, jobs)))
    with trap() as ctrl_c:
        passed_on = False
        while pending or running:
            while pending and free_lines and not ctrl_c.requested:
                method, line = pending.pop(0), free_lines.pop(0)
                proc = ctx.Process(target=_worker, args=(source, method, str(out / method), line),
                                   name=f"poseopt {method}")
                proc.start()
                running[method] = (proc, line)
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
            for method, (proc, line) in list(running.items()):
                if not proc.is_alive():
                    proc.join()
                    code = proc.exitcode if proc.exitcode is not None else 1
                    codes[method] = INTERRUPTED if code < 0 else code  # killed by a signal before its handler was up
                    free_lines.append(line)
                    del running[method]
    return codes, ctrl_c.requested


__all__ = ["run_side_by_side"]
