"""The closed loop with the native loop kernel and with the Python loop, alternating, and
where the native loop's step goes.

Usage: ``python benches/native_loop_ab.py [--runs 6] [--duration 15]``

1. ``--runs`` pairs of ``simulate(pick_and_place_task(), SimConfig(seed=0, duration_s=D,
   native_loop=...))`` with ``native_loop=True`` and ``False`` (both on the native
   dynamics path), alternating (native, python, native, ...) so that a drift of the
   machine's speed hits both alike. The two runs of a pair are the same run to the last
   bit (``tests/test_native_loop.py``); only the time differs. Microseconds per 1 ms step
   (``SimResult.wall_time_s`` over the steps) per run, median and range of each.
2. One ``--duration`` run of the native loop with its native calls timed by
   ``perf_counter_ns``: ``_LoopKernel.run``, which runs the steps natively, the simulated
   person's included, and returns to Python only for an event (a cue, a segment end, the
   gripper, a fit, autonomy, progress); the rest is the loop body's Python around it
   (per step, and the number of returns); MuJoCo's own ``mj_step`` timer
   (``data.timer[mjTIMER_STEP]``), which is part of ``_LoopKernel.run``; and the
   kernel's own split of its steps (``_LoopKernel.set_timing``: the person, the
   controller, MuJoCo, the bookkeeping, the dynamics terms; its clock reads add a
   fraction of a microsecond a step to this run only).

Writes ``benches/results/native_loop_ab.json``. Nothing here asserts on a time.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np


def split(task: Any, spec: Any, duration: float) -> dict[str, Any]:
    import mujoco

    from progauto import sim

    ns: list[int] = []
    kernels: list[Any] = []
    pc = time.perf_counter_ns

    class Kernel:
        """Passes set_payload through and times run."""

        def __init__(self, k: Any) -> None:
            run, rec = k.run, ns.append

            def timed_run(*a: Any) -> Any:
                t0 = pc()
                try:
                    return run(*a)
                finally:
                    rec(pc() - t0)

            self.run = timed_run
            self.set_payload = k.set_payload
            k.set_timing(True)
            kernels.append(k)

    plants: list[Any] = []

    class KeptPlant(sim.Plant):  # type: ignore[misc, valid-type]
        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, **k)
            plants.append(self)

    real = (sim.Plant, sim._native_loop)

    def native_loop(*a: Any) -> tuple[Any, str]:
        k, why = real[1](*a)
        return (Kernel(k) if k is not None else None), why

    sim.Plant, sim._native_loop = KeptPlant, native_loop  # type: ignore[misc, assignment]
    try:
        res = sim.simulate(task, sim.SimConfig(seed=0, duration_s=duration, robot=spec, native_loop=True))
    finally:
        sim.Plant, sim._native_loop = real  # type: ignore[misc]
    steps = len(res.log)
    loop_us = res.wall_time_s * 1e6 / steps
    run_us = float(np.sum(ns)) / steps / 1e3
    tm = plants[-1].data.timer[int(mujoco.mjtTimer.mjTIMER_STEP)]
    timed_steps, inner = kernels[-1].timing()
    return {
        "kernel_parts_us_per_step": dict(inner),
        "kernel_timed_steps": timed_steps,
        "duration_s": duration,
        "us_per_step": loop_us,
        "parts_us_per_step": {"_LoopKernel.run": run_us},
        "run_calls": len(ns),
        "rest_us_per_step": loop_us - run_us,
        "mujoco_step_us": float(tm.duration) / max(int(tm.number), 1) * 1e6,
    }


def main() -> None:
    import _common as common

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--duration", type=float, default=15.0)
    args = ap.parse_args()
    from progauto import scenarios, sim
    from progauto.robot import load_robot

    spec = load_robot(None)
    task = scenarios.pick_and_place_task(spec)

    def run(native: bool):  # type: ignore[no-untyped-def]
        def once():  # type: ignore[no-untyped-def]
            res = sim.simulate(task, sim.SimConfig(seed=0, duration_s=args.duration, robot=spec, native_loop=native))
            assert res.native_loop is native
            return res

        return once

    us = common.alternate(args.runs, [("native", run(True)), ("python", run(False))])
    out = common.ab_result(us, args.runs, args.duration)
    sp = split(task, spec, args.duration)
    out["native_split"] = sp
    print(f"native loop, one {args.duration:g} s run: {sp['us_per_step']:.1f} us a step")
    print(f"  _LoopKernel.run      {sp['parts_us_per_step']['_LoopKernel.run']:6.1f} us ({sp['run_calls']} calls: returns to Python)")
    print(f"  the rest             {sp['rest_us_per_step']:6.1f} us (the loop body's Python at the returns, timing)")
    print(f"  MuJoCo's mj_step (in _LoopKernel.run): {sp['mujoco_step_us']:.1f} us")
    print(f"  inside _LoopKernel.run, by the kernel's own clock ({sp['kernel_timed_steps']} steps):")
    for name, us in sp["kernel_parts_us_per_step"].items():
        print(f"    {us:6.1f} us  {name}")
    path = common.RESULTS_DIR / "native_loop_ab.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
