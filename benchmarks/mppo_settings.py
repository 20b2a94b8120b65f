"""MPPO on a short test path: the effect of the terminal cost, the torque-change penalty and the
step size h (h against h/4 at the same horizon length in time), for both formulations.

usage: python benchmarks/mppo_settings.py [--reference S0 S1] [terminal|smoothing|stepsize ...]

The path is the tests' 4 s L-shaped path (two 0.3 m legs, one 90-degree corner); N = 20 unless
said otherwise.  With ``--reference S0 S1`` it is the reference path from s = S0 to S1 [m]
instead, at the reference feed (L / (T - T_r) of the spec's 45 s law), with the spec's horizon
(N = 65 at h = 25 ms; at h/4 also N = 65, a 0.4 s horizon: N = 260 would take hours).
Prints energy, its loss part, dV, dense errors, step times and IPOPT statuses.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import poseopt
from poseopt.report.figures import fig7_errors, save

PATH = "x,y\n1.40,0.70\n1.55,0.70\n1.70,0.70\n1.70,0.85\n1.70,1.00\n"


def scenario() -> poseopt.Scenario:
    folder = Path(tempfile.mkdtemp())
    (folder / "short.csv").write_text(PATH)
    (folder / "short.toml").write_text(
        'base = "paper"\nname = "short"\n[path]\nwaypoints = "short.csv"\n[timing]\nduration = 4.0\nramp = 0.5\n'
    )
    return poseopt.load_scenario(folder / "short.toml")


def reference_segment(s0: float, s1: float) -> poseopt.Scenario:
    """The reference path's waypoints from s0 to s1 (so its corners keep their shape), at the reference feed."""
    ref = poseopt.load_scenario("paper")
    folder = Path(tempfile.mkdtemp())
    keep = (ref.path.waypoint_s >= s0) & (ref.path.waypoint_s <= s1)
    np.savetxt(folder / "segment.csv", ref.path.waypoints[keep], delimiter=",", header="x,y", comments="")
    length = float(np.ptp(ref.path.waypoint_s[keep]))
    duration = length / ref.timing.feed + ref.timing.ramp
    (folder / "segment.toml").write_text(
        f'base = "paper"\nname = "reference_{s0:g}_{s1:g}"\n[path]\nwaypoints = "segment.csv"\n'
        f"[timing]\nduration = {duration!r}\nramp = {ref.timing.ramp!r}\n"
    )
    return poseopt.load_scenario(folder / "segment.toml")


def run(sc: poseopt.Scenario, label: str, method: str = "mppo", **mppo) -> poseopt.Result:
    if mppo:
        sc = dataclasses.replace(sc, mppo=dataclasses.replace(sc.mppo, **mppo))
    started = time.perf_counter()
    r = poseopt.run(sc, method)
    s, tau = r.summary(), r.trajectory.tau[1:]
    line = (
        f"{label:<38} E {s['energy_J']:8.2f} J  loss {s['energy_loss_J']:7.2f}  "
        f"dV {s['energy_potential_change_J']:8.2f}"
        f"  E-dV {s['energy_J'] - s['energy_potential_change_J']:7.2f}"
    )
    if "step_ms" in s:
        d = s["degree"]
        values = tau[::d] if s["formulation"] == "paper" else tau
        jumps = np.abs(np.diff(values, axis=0))
        line += (
            f"  rmse_dense {s['rmse_dense_m']:.2e}  max_dense {s['max_error_dense_m']:.2e}"
            f"  tcp_end {s['tcp_speed_end_m_s']:.2e}  jumps mean {jumps.mean(0).round(1)} max {jumps.max(0).round(0)}"
            f"  step median {s['step_ms']['median']:.0f} ms  {s['solver_status']}"
        )
    print(f"{line}  ({time.perf_counter() - started:.0f} s)", flush=True)
    return r


def main() -> None:
    args = sys.argv[1:]
    segment = None
    if args[:1] == ["--reference"]:
        segment, args = (float(args[1]), float(args[2])), args[3:]
    parts = args or ["terminal", "smoothing", "stepsize"]
    sc = scenario() if segment is None else reference_segment(*segment)
    if segment is not None:
        print(f"reference path s = {segment[0]:g} .. {segment[1]:g} m, {sc.timing.duration:.2f} s", flush=True)
    base = {"horizon": 20 if segment is None else 65}
    if "terminal" in parts:
        run(sc, "A: IK", "ik")
        run(sc, "B: Energy IK", "energy-ik")
        for label, extra in [
            ("terminal none", {"terminal_cost": "none"}),
            ("terminal stored", {"terminal_cost": "stored"}),
            ("terminal energy, hold = remaining", {"terminal_hold_time": 0.0}),
            ("terminal energy, hold <= 0.5 s", {"terminal_hold_time": 0.5}),
            ("terminal energy, hold <= 2 s (default)", {}),
        ]:
            run(sc, label, **base, **extra)
    if "smoothing" in parts:
        for form in ("collocated", "paper"):
            for rho in (0.0, 1e-3, 1e-2, 0.1, 10.0):
                run(sc, f"{form}, torque_smoothing {rho:g}", **base, formulation=form, torque_smoothing=rho)
    if "stepsize" in parts:
        results = []
        for form in ("collocated", "paper"):
            for h, n in ((0.025, 10), (0.00625, 40)) if segment is None else ((0.025, 65), (0.00625, 65)):
                results.append(
                    run(sc, f"{form}, h = {1e3 * h:g} ms, N = {n}", formulation=form, h=h, horizon=n, settle_limit=0.5)
                )
        folder = Path("out") / "benchmarks"
        print("Fig. 7:", *save(fig7_errors(results), folder, f"fig7_stepsize_{sc.name}"))


if __name__ == "__main__":
    main()
