"""One-off parameter studies behind the figures in `sync.rs`, `params.rs` and the README
that the sweep does not produce: the same scenarios as `progauto run`, over seeds, with
`Params` (and sensor) overrides.

Usage::

    python benches/param_study.py pick-and-place '{"max_phase_accel": 0.5}'   # 10 seeds x 90 s,
        # both operators (timing variation 0 and 5 %), with and without fixtures
    python benches/param_study.py modification '{}' --seeds 5 --duration 250
    python benches/param_study.py modification '{}' --seeds 5 --duration 250 --operator '{"least_jerk_via_times": true}'
    python benches/param_study.py sync-comparison '{}' --seeds 10   # --timing 0.2: 20 % timing variation;
        # --operator '{"rest_yield": 0}': the earlier simulated person
    python benches/param_study.py pick-and-place '{}' --noise 1.0 --seeds 5 --timing 0.05 --fixtures-only
    python benches/param_study.py pick-and-place '{}' --segment-duration 4.5   # a faster person (the default 5.5 is the paper's pace)

Prints one line per group (median [min, max] of the demonstrations to autonomy over the
seeds that reached it, (reached/seeds); the worst energy residual and feedforward) or per
seed (modification, sync comparison). Runs two processes at a time. No timing enters.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np


def _params(kw: dict[str, Any]) -> Any:
    from progauto import Params

    return Params(**kw)


def _pick_and_place(job: tuple[bool, int, float, float, dict[str, Any], float, Any]) -> dict[str, Any]:
    from progauto import scenarios
    from progauto.metrics import run_metrics
    from progauto.operator import OperatorParams
    from progauto.robot import load_robot
    from progauto.sim import SimConfig, simulate

    fixtures, seed, timing, duration, kw, noise, segment_s, op_kw = job
    op = replace(OperatorParams(), **{**op_kw, "timing_std": timing})
    if noise == 0.0:
        m, _ = scenarios.run_pick_and_place(
            fixtures=fixtures, seed=seed, duration_s=duration, operator=op, params=_params(kw),
            segment_duration_s=segment_s,
        )
    else:
        spec = load_robot(None)
        prm = _params(kw).replace(fixtures_enabled=fixtures)
        cfg = SimConfig(
            params=prm, operator=op, seed=seed, duration_s=duration, robot=spec,
            force_noise_std_n=noise, torque_noise_std_nm=0.05 * noise, filter_cutoff_hz=30.0,
        )  # fmt: skip
        m = run_metrics(simulate(scenarios.pick_and_place_task(spec, segment_duration_s=segment_s), cfg))
    return {"fixtures": fixtures, "seed": seed, "timing": timing, **m}


def _modification(job: tuple[int, float, dict[str, Any], dict[str, Any]]) -> dict[str, Any]:
    from progauto import scenarios
    from progauto.operator import OperatorParams

    seed, duration, kw, op_kw = job
    # The scenario's practised person (timing variation 0), with the overrides.
    op = replace(OperatorParams(), **{"timing_std": 0.0, **op_kw})
    m, res = scenarios.run_modification(seed=seed, duration_s=duration, params=_params(kw), operator=op)
    t = res.log.time[: len(res.log)]
    m["autonomy_entered_at_s"] = [round(float(t[k]), 1) for k in np.flatnonzero(res.log["autonomy_entered"] > 0.5)]
    m["seed"] = seed
    return m


def _sync(job: tuple[int, float, dict[str, Any], Any, dict[str, Any]]) -> dict[str, Any]:
    from progauto import scenarios
    from progauto.operator import OperatorParams

    seed, duration, kw, timing, op_kw = job
    changes = dict(op_kw) if timing is None else {**op_kw, "timing_std": timing}
    op = replace(OperatorParams(), **changes) if changes else None
    m, _ = scenarios.run_sync_comparison(seed=seed, duration_s=duration, params=_params(kw), operator=op)
    return {"seed": seed, **m["variants"]}


def _demos(rows: list[dict[str, Any]]) -> str:
    d = [r["demonstrations_to_autonomy"] for r in rows]
    ok = [x for x in d if x is not None]
    s = f"{np.median(ok):.0f} [{min(ok)}, {max(ok)}] ({len(ok)}/{len(d)})" if ok else f"none of {len(d)}"
    t = [r["time_to_autonomy_s"] for r in rows if r.get("time_to_autonomy_s") is not None]
    if t:
        s += f", at {np.median(t):.1f} [{min(t):.1f}, {max(t):.1f}] s"
    return f"{s}, per seed {d}"


def _bounds(rows: list[dict[str, Any]]) -> str:
    return (
        f"energy <= {max(r['energy_balance_max_J'] for r in rows):.4f} J "
        f"({max(r['energy_balance_with_unmodelled_J'] for r in rows):.4f} with the gripper's wrench counted), feedforward <= "
        f"{max(r['peak_feedforward_N'] for r in rows):.1f} N / {max(r['peak_feedforward_Nm'] for r in rows):.2f} N m"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", choices=["pick-and-place", "modification", "sync-comparison"])
    ap.add_argument("params", nargs="?", default="{}", help="Params overrides as JSON (default {})")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=None, help="s (default 90, 150, 70 by scenario)")
    ap.add_argument("--timing", type=float, action="append", help="operator timing variation(s) (pick-and-place default 0 and 0.05; sync-comparison: one, default the nominal 0.05)")
    ap.add_argument("--fixtures-only", action="store_true")
    ap.add_argument("--operator", default="{}", help='OperatorParams overrides as JSON, e.g. \'{"rest_yield": 0}\' or \'{"least_jerk_via_times": true}\' (pick-and-place: --timing sets timing_std)')
    ap.add_argument("--noise", type=float, default=0.0, help="wrist force noise, N (30 Hz filter)")
    ap.add_argument("--segment-duration", type=float, default=None, help="pick-and-place: the person's segment duration, s (default: the scenario's, scenarios.PICK_AND_PLACE_SEGMENT_S, 5.5, the paper's pace)")
    args = ap.parse_args()
    kw = json.loads(args.params)
    op_kw = json.loads(args.operator)
    t0 = time.time()
    print(
        f"{args.scenario}, params {kw}, seeds 0-{args.seeds - 1}"
        + (f", noise {args.noise} N" if args.noise else "")
        + (f", segments of {args.segment_duration:g} s" if args.segment_duration is not None else "")
        + (f", operator {op_kw}" if op_kw else "")
    )
    with ProcessPoolExecutor(2) as ex:
        if args.scenario == "pick-and-place":
            duration = args.duration or 90.0
            timings = args.timing or [0.0, 0.05]
            fixtures = (True,) if args.fixtures_only else (True, False)
            jobs = [
                (f, s, tm, duration, kw, args.noise, args.segment_duration, op_kw)
                for f in fixtures
                for tm in timings
                for s in range(args.seeds)
            ]
            rows = list(ex.map(_pick_and_place, jobs))
            for f in fixtures:
                for tm in timings:
                    sel = [r for r in rows if r["fixtures"] == f and r["timing"] == tm]
                    print(f"  fixtures={f!s:5} timing {tm:g}: {_demos(sel)}; {_bounds(sel)}")
        elif args.scenario == "modification":
            duration = args.duration or 150.0
            for m in ex.map(_modification, [(s, duration, kw, op_kw) for s in range(args.seeds)]):
                print(
                    f"  seed {m['seed']}: kappa < 0.5 after {m.get('kappa_below_half_after_s')} s, re-entered "
                    f"{m.get('fixture_reentered')}, re-fit within {1e3 * m.get('relearned_path_max_deviation_m', float('nan')):.1f} mm, "
                    f"autonomy entered at {m['autonomy_entered_at_s']} s; {_bounds([m])}"
                )
        else:
            duration = args.duration or 70.0
            timing = args.timing[0] if args.timing else None  # default: the scenario's (nominal) person
            for r in ex.map(_sync, [(s, duration, kw, timing, op_kw) for s in range(args.seeds)]):
                parts = [
                    f"{name}: demos {v['demonstrations_to_autonomy']}, RMS {v['rms_orientation_error_rad']:.3f} rad / "
                    f"{1e3 * v['rms_tracking_error_m']:.1f} mm, {_bounds([v])}"
                    for name, v in r.items()
                    if name != "seed"
                ]
                print(f"  seed {r['seed']}: " + " | ".join(parts))
    print(f"({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
