"""How far a relative change of 1e-9 in one input moves C's and D's results.

Runs each method on the scenario as it is and on variants with one input perturbed -- the cart's
mass times (1 + 1e-9), and the start pose's rail position moved by 1e-9 m -- each in a process of
its own (two at a time on two cores), and prints E - dV (the energy spent), E, the duration and
the end phase's choice, with each variant's relative change against the unperturbed run.

    python benchmarks/robustness.py                       # the reference scenario, C and D (about 6 min)
    python benchmarks/robustness.py SCENARIO --methods mppo smppo mppo-3joint --jobs 2

On a 3-D cell (``kr210``) the inputs perturbed are the track carriage's mass and the workpiece
frame's origin (x + 1e-9 m).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


def _variants(scenario: str) -> dict[str, str]:
    import poseopt

    sc = poseopt.load_scenario(scenario)
    if sc.chain is None:  # a 3-D cell: its track's carriage, and the workpiece frame moved along x
        mass = sc.cell.cell.track.carriage.mass
        frame = sc.path_spec["frame"]
        origin = [frame["origin"][0] + 1e-9, *frame["origin"][1:]]
        return {
            "as is": "",
            "carriage mass x (1 + 1e-9)": f"[robot.track]\nmass = {mass * (1 + 1e-9)!r}\n",
            "workpiece frame x + 1e-9 m": f"[path]\nframe = {{ origin = {origin!r}, rpy = {list(frame['rpy'])!r} }}\n",
        }
    cart = next(b for b in sc.chain.bodies if b.joint == sc.chain.joints[0].name)
    first = sc.chain.joints[0].name
    start = dict(sc.start)
    start[first] = start.get(first, 0.0) + 1e-9
    pose = ", ".join(f"{k} = {v!r}" for k, v in start.items())
    return {
        "as is": "",
        "cart mass x (1 + 1e-9)": f"[robot.bodies.{cart.name}]\nmass = {cart.mass * (1 + 1e-9)!r}\n",
        f"start {first} + 1e-9 m": f"[start]\nq = {{ {pose} }}\n",
    }


def _run(folder: Path, scenario: str, lines: str, method: str) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    base = str(Path(scenario).resolve()) if Path(scenario).is_file() else scenario  # (a file, or a built-in name)
    (folder / "s.toml").write_text(f'base = "{base}"\n{lines}')
    out = folder / method
    subprocess.run(
        [sys.executable, "-m", "poseopt", "run", str(folder / "s.toml"), "--method", method, "--out", str(out)],
        check=True,
        capture_output=True,
    )
    return json.loads((out / "summary.json").read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="paper")
    parser.add_argument("--methods", nargs="+", default=["mppo", "smppo"])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    variants = _variants(args.scenario)
    root = Path(tempfile.mkdtemp(prefix="poseopt-robustness-"))
    cases = [(m, name, lines) for m in args.methods for name, lines in variants.items()]
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {
            (m, name): pool.submit(_run, root / f"v{i}", args.scenario, lines, m)
            for i, (m, name, lines) in enumerate(cases)
        }
    print(f"scenario {args.scenario}; results in {root}")
    for method in args.methods:
        base = futures[(method, "as is")].result()
        spent0 = base["energy_J"] - base["energy_potential_change_J"]
        for name in variants:
            s = futures[(method, name)].result()
            spent = s["energy_J"] - s["energy_potential_change_J"]
            change = f"{(spent - spent0) / abs(spent0):+.2e}" if name != "as is" else "       -"
            kept = s.get("end_phase_start", {}).get("kept", "-")
            print(
                f"  {method:<12} {name:<24} E-dV {spent:9.3f} J ({change})  E {s['energy_J']:9.3f} J  "
                f"duration {s['duration_s']:6.3f} s  end phase kept {kept}  status {s['status']}"
            )


if __name__ == "__main__":
    main()
