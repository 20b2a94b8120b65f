"""Set-up time of the horizon NLP's derivatives: derived on one interval and mapped over the
horizon (``HorizonNLP.structure``, the default), compiled (``derivatives = "compiled"``, the
default) or interpreted, against derived from the whole horizon's f and g (``structure=None``,
as before), and what one call of each costs afterwards.

usage: python benchmarks/setup_time.py [--calls K] [--flat]

For C (5 and 3 joints) and D on the reference scenario (N_h = 65, n_c = 4): the seconds to build
``HorizonNLP.derivatives``, the median of K calls (default 30) of ``grad_f``, ``jac_g``,
``hess_lag`` and the real-time iterations' stationarity check (``HorizonNLP.newton_functions``:
the Lagrangian's gradient by reverse mode, and g) at one random point (through CasADi's buffers,
as IPOPT and the real-time iterations call them), and the largest difference to the first row's.
Rows: ``interpreted`` (CasADi's interpreter), ``compiled`` (C code, compiled into an empty cache
folder: the set-up includes the compiler's time), ``cached`` (the same, loaded from the cache),
and with ``--flat`` the whole-horizon derivatives (they are the same functions: test_mppo.py
checks them against CasADi's own). Wall times on a shared machine: compare rows of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time

import numpy as np

import poseopt
from poseopt.ocp.transcription import build_horizon_nlp
from poseopt.runtime.calls import BufferedCall


def measure(nlp, calls: int, rng: np.random.Generator) -> tuple[float, dict[str, float], dict[str, list]]:
    started = time.perf_counter()
    fns = nlp.derivatives
    setup = time.perf_counter() - started
    lbx, ubx = nlp.bounds(0.0, 1e9)
    x = rng.uniform(np.maximum(lbx, -1.0), np.minimum(ubx, 1.0))
    p, lam = rng.uniform(-1.0, 1.0, nlp.p.numel()), rng.uniform(-1.0, 1.0, nlp.g.numel())
    times, values = {}, {}
    functions = {**fns, "stationarity": nlp.newton_functions[1]}
    for name, args in (
        ("grad_f", (x, p)),
        ("jac_g", (x, p)),
        ("hess_lag", (x, p, 1.0, lam)),
        ("stationarity", (x, p, lam)),
    ):
        call = BufferedCall(functions[name])
        seconds = []
        for _ in range(calls):
            t = time.perf_counter()
            values[name] = call(*args)
            seconds.append(time.perf_counter() - t)
        times[name] = 1e3 * float(np.median(seconds))
    return setup, times, values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=30)
    parser.add_argument("--flat", action="store_true", help="also the whole-horizon derivatives (slow: 15-25 s each)")
    args = parser.parse_args()
    sc = poseopt.load_scenario("paper")
    three = sc.reduced_robot
    cases = [
        ("C", lambda **kw: build_horizon_nlp(sc.robot, sc.drives, dataclasses.replace(sc.mppo, **kw))),
        ("C 3-joint", lambda **kw: build_horizon_nlp(three, sc.drives_for(three), dataclasses.replace(sc.mppo, **kw))),
        ("D", lambda **kw: build_horizon_nlp(sc.robot, sc.drives, dataclasses.replace(sc.smppo, **kw), sc.path)),
    ]
    header = f"{'method':10s} {'derivatives':12s} {'set-up':>8s} {'grad_f':>9s} {'jac_g':>9s} {'hess_lag':>9s}"
    print(header + f" {'stationarity':>12s}  difference")
    os.environ["POSEOPT_CACHE"] = tempfile.mkdtemp(prefix="poseopt-cache-")  # empty: the first build compiles
    for label, build in cases:
        rows = [("interpreted", build(derivatives="interpreted")), ("compiled", build()), ("cached", build())]
        if args.flat:
            rows.append(("whole", dataclasses.replace(rows[0][1], structure=None)))
        first = None
        for name, nlp in rows:
            setup, times, values = measure(nlp, args.calls, np.random.default_rng(0))
            first = first or values
            diff = max(
                float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))
                for k in values
                for a, b in zip(values[k], first[k])
            )
            how = f" ({nlp.evaluation})" if nlp.evaluation.startswith("interpreted (") else ""
            print(
                f"{label:10s} {name:12s} {setup:7.2f}s "
                + " ".join(f"{times[k]:{10 if k == 'stationarity' else 7}.2f}ms" for k in times)
                + f"  {diff:.1e} (relative){how}",
                flush=True,
            )


if __name__ == "__main__":
    main()
