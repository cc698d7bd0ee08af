"""The closed loop with and without the unmodelled-wrench bookkeeping, alternating, and
the run-to-run spread of one configuration on this machine.

Usage: ``python benches/unmodelled_ab.py [--runs 8] [--duration 15]``

``--runs`` pairs of ``simulate(pick_and_place_task(), SimConfig(seed=0, duration_s=D,
unmodelled_wrench=flag))``, the two flags alternating (on, off, on, off, ...) so that a
drift of the machine's speed hits both alike. Prints microseconds per 1 ms step (the
loop's wall time, ``SimResult.wall_time_s``, over its steps) per run, and the median and
range of each flag. Writes ``benches/results/unmodelled_ab.json``. Nothing here asserts
on a time.
"""

from __future__ import annotations

import argparse
import json


def main() -> None:
    import _common as common

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=15.0)
    args = ap.parse_args()
    from progauto import scenarios
    from progauto.robot import load_robot
    from progauto.sim import SimConfig, simulate

    spec = load_robot(None)
    task = scenarios.pick_and_place_task(spec)

    def run(flag: bool):  # type: ignore[no-untyped-def]
        return lambda: simulate(task, SimConfig(seed=0, duration_s=args.duration, robot=spec, unmodelled_wrench=flag))

    us = common.alternate(args.runs, [("on", run(True)), ("off", run(False))])
    info = common.machine_info()
    common.print_machine(info)
    out = {"machine": info, "runs": args.runs, "duration_s": args.duration, "load_average": common.load_average()}
    common.summarise_alternating(us, "unmodelled_wrench", out)
    path = common.RESULTS_DIR / "unmodelled_ab.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
