"""Cost of one guided step of the plain NumPy baseline (benches/numpy_baseline.py) against
the core's ``Controller.step_into`` on the same replayed session.

Usage: ``python benches/bench_baseline.py [--calls N]``

The skill is taught on the point-mass plant of benches/_session.py and a guided session
of 3000 cycles is recorded with the core in closed loop (person 25 % slower than taught, so
the DMP waits for them; no push; default Params). Before anything is timed, the baseline replays the
whole session free-running and must give the core's F_tau, kappa, x_t and tau at every
step to 1e-9 relative (tests/test_baseline.py checks more sessions, step by step too).
Then both are timed per call (``perf_counter_ns``, timer overhead subtracted, GC paused),
restarted at the segment start every 3000 calls outside the timed region.

Writes benches/results/baseline.json and baseline.md.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import _common as common
import _session as session
import progauto
from numpy_baseline import NumpyGuidedController

RTOL = 1e-9
F_FLOOR = 1e-3  # N, floor of the wrench scale in the relative comparison


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--calls", type=int, default=30_000, help="timed calls of the baseline (default 30000)"
    )
    ap.add_argument(
        "--core-calls", type=int, default=102_000, help="timed calls of the core (default 102000)"
    )
    args = ap.parse_args()

    info = common.machine_info()
    common.print_machine(info)

    sess = session.record_guided(push_at=None, duration=2.5, offset=(0.0, 0.0, 0.0))
    steps = len(sess.p)
    dt, lam, c_x = session.DT, sess.lam, sess.c_x
    P, Q, V, F = sess.p, sess.q, sess.v, sess.f_h

    # 1. The baseline computes the same thing (free-running over the whole session).
    ref_f = sess.signal("f_tau")
    ref = {n: sess.signal(n).ravel() for n in ("kappa", "x_t", "tau")}
    b = NumpyGuidedController(sess.dmp, sess.params, *sess.m0)
    worst = {"f_tau": 0.0, "kappa": 0.0, "x_t": 0.0, "tau": 0.0}
    for k in range(steps):
        r = b.step(dt, P[k], Q[k], V[k], F[k], lam, c_x)
        worst["f_tau"] = max(
            worst["f_tau"],
            float(
                np.max(np.abs(r.f_tau - ref_f[k])) / max(float(np.max(np.abs(ref_f[k]))), F_FLOOR)
            ),
        )
        worst["kappa"] = max(
            worst["kappa"], abs(r.kappa - ref["kappa"][k]) / max(ref["kappa"][k], F_FLOOR)
        )
        worst["x_t"] = max(worst["x_t"], abs(r.x_t - ref["x_t"][k]) / ref["x_t"][k])
        worst["tau"] = max(worst["tau"], abs(r.tau - ref["tau"][k]) / ref["tau"][k])
    agree = all(v <= RTOL for v in worst.values())
    print(
        f"agreement over {steps} steps (largest relative difference): "
        + ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
        + (" -> same results" if agree else " -> DIFFERENT")
    )
    if not agree:
        raise SystemExit("the baseline does not compute the core's step; not timing it")

    kappa_before = np.concatenate(([sess.params.kappa_0], ref["kappa"][:-1]))
    at_zero = float(np.mean(kappa_before <= 0.0))
    print(f"{at_zero * 100:.0f} % of the cycles start at kappa = 0")
    overhead = common.timer_overhead_ns()
    print(f"timer overhead: {overhead:.0f} ns, subtracted\n")
    pc = time.perf_counter_ns

    def time_baseline(n: int) -> np.ndarray:
        out = np.empty(n, dtype=np.int64)
        i = 0
        while i < n:
            bl = NumpyGuidedController(sess.dmp, sess.params, *sess.m0)
            step = bl.step
            for k in range(min(steps, n - i)):
                a, bq, c, d = P[k], Q[k], V[k], F[k]
                t0 = pc()
                step(dt, a, bq, c, d, lam, c_x)
                t1 = pc()
                out[i] = t1 - t0
                i += 1
        return out

    ctrl = progauto.Controller(sess.params)
    f_out = np.zeros(6)

    def time_core(n: int) -> np.ndarray:
        out = np.empty(n, dtype=np.int64)
        i = 0
        step_into = ctrl.step_into
        while i < n:
            sess.restart(ctrl)
            for k in range(min(steps, n - i)):
                a, bq, c, d = P[k], Q[k], V[k], F[k]
                t0 = pc()
                step_into(dt, a, bq, c, d, lam, c_x, f_out)
                t1 = pc()
                out[i] = t1 - t0
                i += 1
        return out

    with common.GcPaused():
        time_baseline(steps)  # warm-up
        base = common.stats_us(time_baseline(args.calls), overhead)
        core = common.stats_us(time_core(args.core_calls), overhead)
    results = {"numpy baseline step": base, "progauto Controller.step_into": core}
    headers = ["call", "calls", "median us", "p99 us", "p99.9 us", "max us", "mean us"]
    rows = [
        [n, r["n"], r["median_us"], r["p99_us"], r["p999_us"], r["max_us"], r["mean_us"]]
        for n, r in results.items()
    ]
    print(common.text_table(headers, rows))
    speedup = {
        "median": base["median_us"] / core["median_us"],
        "p99": base["p99_us"] / core["p99_us"],
    }
    print(
        f"\nprogauto is {speedup['median']:.0f}x faster at the median, {speedup['p99']:.0f}x at p99"
    )
    print(
        f"a 1 kHz cycle is 1000 us: the baseline uses {base['median_us'] / 10:.1f} % of it at the median"
    )

    data = {
        "benchmark": "baseline",
        "machine": info,
        "setup": {
            "session": "guided, 3000 cycles at 1 kHz, point-mass plant, person 25 % slower than taught, no push",
            "params": "Params() defaults",
            "damping_update_period": sess.params.damping_update_period,
            "timer_overhead_ns": overhead,
            "agreement_largest_relative_difference": worst,
            "fraction_of_cycles_at_kappa_0": at_zero,
        },
        "results": results,
        "speedup": speedup,
        "load_average_at_end": common.load_average(),
    }
    md = (
        "### NumPy baseline of the guided step (`benches/bench_baseline.py`)\n\n"
        + common.machine_md(info)
        + "\n"
    )
    md += common.md_table(headers, rows) + "\n\n"
    md += (
        f"Same replayed guided session for both; before timing, the baseline reproduced the core's F_tau, kappa, "
        f"x_t and tau at all {steps} steps (largest relative difference "
        f"{max(worst.values()):.1e}). progauto is {speedup['median']:.0f}x faster at the median and "
        f"{speedup['p99']:.0f}x at p99.\n"
    )
    jp, mp = common.write_results("baseline", data, md)
    print(f"\nwrote {jp} and {mp}")


if __name__ == "__main__":
    main()
