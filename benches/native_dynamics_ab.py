"""The closed loop with the native dynamics path and with Pinocchio's Python bindings,
alternating, and ``Dynamics.compute`` alone on each path.

Usage: ``python benches/native_dynamics_ab.py [--runs 6] [--duration 15]``

``--runs`` pairs of ``simulate(pick_and_place_task(), SimConfig(seed=0, duration_s=D))``
with ``Dynamics(native=True)`` and ``Dynamics(native=False)`` (patched into
``progauto.sim``) and the Python loop on both (``SimConfig(native_loop=False)``: the
native loop needs the native path, so without the pin the A/B would also measure the
loop; ``benches/native_loop_ab.py`` measures that), alternating (native, python, native, ...) so that a drift of the
machine's speed hits both alike; the two runs of a pair are the same run to the last bit
(``tests/test_robot.py``), so only the time differs. Prints microseconds per 1 ms step (the
loop's wall time, ``SimResult.wall_time_s``, over its steps) per run and the median and
range of each path, then ``Dynamics.compute`` alone (20 000 calls at random states, median
of 5 repeats). Writes ``benches/results/native_dynamics_ab.json``. Nothing here asserts on
a time.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main() -> None:
    import _common as common

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--duration", type=float, default=15.0)
    args = ap.parse_args()
    from progauto import scenarios, sim
    from progauto.dynamics import Dynamics
    from progauto.robot import load_robot

    spec = load_robot(None)
    task = scenarios.pick_and_place_task(spec)
    original = sim.Dynamics

    def run(native: bool):  # type: ignore[no-untyped-def]
        class Pinned(Dynamics):
            def __init__(self, *a, **k):  # type: ignore[no-untyped-def]
                super().__init__(*a, native=native, **k)

        def once():  # type: ignore[no-untyped-def]
            sim.Dynamics = Pinned  # type: ignore[misc]
            try:
                return sim.simulate(task, sim.SimConfig(seed=0, duration_s=args.duration, robot=spec, native_loop=False))
            finally:
                sim.Dynamics = original  # type: ignore[misc]

        return once

    us = common.alternate(args.runs, [("native", run(True)), ("python", run(False))])
    out = common.ab_result(us, args.runs, args.duration)
    rng = np.random.default_rng(0)
    states = [(rng.uniform(-1.5, 1.5, spec.n_arm), rng.uniform(-1.0, 1.0, spec.n_arm)) for _ in range(100)]
    for native in (True, False):
        dyn = Dynamics(spec, native=native)
        compute = dyn.compute
        reps = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(200):
                for q, qd in states:
                    compute(q, qd)
            reps.append((time.perf_counter() - t0) / 20000 * 1e6)
        label = "native" if native else "python"
        print(f"Dynamics.compute alone, {label:6s}: median {np.median(reps):.2f} us (repeats {np.round(reps, 2).tolist()})")
        out[f"compute_{label}_us"] = reps
    path = common.RESULTS_DIR / "native_dynamics_ab.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
