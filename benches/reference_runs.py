"""Five reference runs, saved, and compared bit for bit with an earlier save: the check that
a change which should not alter any result (a port to native code, a faster path) does not.

Usage:
    python benches/reference_runs.py OUT.npz [--compare EARLIER.npz]

The runs (about 2 minutes on a 2-core VM): pick-and-place seed 3 over 30 s; without
fixtures with the least-jerk person, seed 1, 20 s; the modification, seed 2, 110 s
(release, let-go, grab, push); both sync-comparison variants, seed 0, 40 s. For each it
saves the step log, the person's wrench and the joint torques; ``--compare`` reports,
per array, whether the float64 bit patterns are equal, and exits 1 if any differs.
Used for the native person and loop (2026-12-22: equal to f325394's after each commit).
Nothing here is timed.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np


def runs() -> dict[str, np.ndarray]:
    from progauto import scenarios
    from progauto.operator import OperatorParams

    out = {}
    _, r = scenarios.run_pick_and_place(seed=3, duration_s=30.0)
    res = {"pp": r}
    _, res["pp_lj"] = scenarios.run_pick_and_place(
        seed=1, fixtures=False, duration_s=20.0, operator=replace(OperatorParams(), least_jerk_via_times=True)
    )
    _, res["mod"] = scenarios.run_modification(seed=2, duration_s=110.0)
    _, both = scenarios.run_sync_comparison(seed=0, duration_s=40.0)
    res["sync_po"], res["sync_p"] = both["position+orientation"], both["position-only"]
    for key, r in res.items():
        n = len(r.log)
        out[key + "_log"] = r.log.rows[:n]
        out[key + "_person"] = r.person_wrench
        out[key + "_torque"] = r.joint_torque
        kinds = [e[1] for e in r.operator_events]
        print(f"{key}: {n} steps, {len(kinds)} person events, native loop {r.native_loop}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("--compare", default=None)
    args = ap.parse_args()
    data = runs()
    np.savez(args.out, **data)
    print(f"wrote {args.out}")
    if args.compare is None:
        return 0
    before = np.load(args.compare)
    differ = 0
    for key in sorted(set(before.files) | set(data)):
        a, b = before.get(key), data.get(key)
        same = a is not None and b is not None and a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))
        differ += not same
        print(f"{key:16s} {'equal to the last bit' if same else 'DIFFERS'}")
    print(f"{differ} of {len(set(before.files) | set(data))} arrays differ from {args.compare}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
