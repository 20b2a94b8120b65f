"""Sweep throughput with 1 and 2 Dask workers on this machine (issue 23's scale benchmark).

usage: python benchmarks/sweep_throughput.py [--cases 16] [--method mppo] [--first 10] [--step 0.5]

A sweep of CASES durations (FIRST, FIRST + STEP, ... seconds) of C (or another method, with the
reference's horizon settings) on the 0.6 m test path, run from scratch into a temporary folder
with ``--workers 1`` and then ``--workers 2``; prints both wall times (the local cluster's start
and each worker's imports included) and their ratio, and checks that both give the same energies
to the last digit; and each case's solve time alone (1 worker) and beside another (2 workers).
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHORT = "x,y\n1.40,0.70\n1.55,0.70\n1.70,0.70\n1.70,0.85\n1.70,1.00\n"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cases", type=int, default=16)
    parser.add_argument("--method", default="mppo")
    parser.add_argument("--first", type=float, default=10.0, help="[s] the first case's duration")
    parser.add_argument("--step", type=float, default=0.5, help="[s] between the cases' durations")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "p.csv").write_text(SHORT)
        (folder / "s.toml").write_text(
            'base = "paper"\n[path]\nwaypoints = "p.csv"\n[timing]\nduration = 4.0\nramp = 0.5\n'
        )
        durations = ", ".join(f"{args.first + args.step * i:g}" for i in range(args.cases))
        (folder / "sweep.toml").write_text(
            f'scenario = "s.toml"\nmethods = ["{args.method}"]\n[axes]\n"timing.duration" = [{durations}]\n'
        )
        times, energies, case_times = {}, {}, {}
        for workers in (1, 2):
            out = folder / f"out{workers}"
            started = time.perf_counter()
            cmd = [sys.executable, "-m", "poseopt", "sweep", str(folder / "sweep.toml"), "--out", str(out)]
            subprocess.run([*cmd, "--workers", str(workers)], check=True, capture_output=True)
            times[workers] = time.perf_counter() - started
            with open(out / "sweep.csv", newline="") as fh:
                rows = list(csv.DictReader(fh))
            energies[workers] = [row["energy_J"] for row in rows]
            case_times[workers] = [
                json.loads((out / row["folder"] / "summary.json").read_text())["solve_time_s"] for row in rows
            ]
        print(f"{args.cases} cases of {args.method}: 1 worker {times[1]:.1f} s, 2 workers {times[2]:.1f} s, ")
        print(f"throughput ratio {times[1] / times[2]:.2f}; energies identical: {energies[1] == energies[2]}")
        slower = statistics.median(b / a for a, b in zip(case_times[1], case_times[2]))
        print(
            f"a case's solve time, median: {statistics.median(case_times[1]):.1f} s alone, "
            f"{statistics.median(case_times[2]):.1f} s beside another ({slower:.2f} x, case by case): "
            f"a ratio of {2 / slower:.2f} is what two cores give at that speed"
        )


if __name__ == "__main__":
    main()
